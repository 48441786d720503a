#pragma once
// pcl::ProjectiveIcpRegistration: the refine module's projective point-to-plane ICP
// (doc/refine.md) as a pcl::Registration for organized targets, to follow any method that
// gives a pose (PPF, the forest, a tracker's last pose):
//
//   pcl::ProjectiveIcpRegistration<pcl::PointXYZ> refine;
//   refine.setInputSource(model_points);       // the object's surface samples (model frame, m)
//   refine.setSourceNormals(model_normals);    // their outward normals
//   refine.setInputTarget(kinect_cloud);       // organized scene cloud (metres)
//   refine.align(aligned, ppf.getFinalTransformation());
//   if (refine.hasConverged()) pose = refine.getFinalTransformation();
//
// No k-d tree is built: pairs come from projecting the model into the target's image.
#include <hocp/refine/occlusion_score.h>
#include <hocp/registration/ihf_registration.h>

#include <pcl/point_types.h>
#include <pcl/registration/registration.h>

namespace pcl {

/** \brief Projective point-to-plane ICP (hocp::refineProjective) as a pcl::Registration.
 *
 * The source is the object's surface points (model frame, metres) with their outward
 * normals (setSourceNormals()); the target is an organized scene cloud in metres, of the
 * same point type (PCL 1.13's Registration::initCompute() does not compile for a source
 * and target of different types: CorrespondenceEstimationBase::KdTreeReciprocalPtr is the
 * target's tree type). No k-d tree is built on the target. align(output, guess) refines the guess
 * inside a 2D box (setBox(), else the source's projection under the guess, enlarged by 10%)
 * and sets getFinalTransformation() to the model-to-camera pose; getScore() is the refined
 * pose's occlusion-aware score. hasConverged() is true when the refinement took a step with
 * enough pairs (getResult().converged says whether the last step was below the
 * thresholds). It never throws for bad data: hasConverged() is false and
 * getFailureReason() says why (an unorganized target, a source without normals, ...).
 *
 * Instantiated for PointXYZ, PointXYZRGB and PointXYZRGBA; for others define
 * PCL_NO_PRECOMPILE before including this header, or include
 * `hocp/registration/impl/projective_icp_registration.hpp`.
 */
template <typename PointT, typename Scalar = float>
class ProjectiveIcpRegistration : public Registration<PointT, PointT, Scalar> {
public:
  using Base = Registration<PointT, PointT, Scalar>; ///< pcl::Registration
  using typename Base::Matrix4;
  using typename Base::PointCloudSource;
  using Ptr = shared_ptr<ProjectiveIcpRegistration<PointT, Scalar>>;            ///< shared pointer
  using ConstPtr = shared_ptr<const ProjectiveIcpRegistration<PointT, Scalar>>; ///< shared pointer to const

  ProjectiveIcpRegistration()
  {
    this->reg_name_ = "ProjectiveIcpRegistration";
    // Pairs come from the image: the target's k-d tree is built only if getFitnessScore() asks.
    this->setSearchMethodTarget(typename Base::KdTreePtr(new hocp::detail::KdTreeOnFirstSearch<PointT>));
  }

  /** \brief The outward normals of the source points, one per point (model frame). */
  void setSourceNormals(const PointCloud<Normal>::ConstPtr& normals) { normals_ = normals; }
  /** \brief The normals set by setSourceNormals(). */
  PointCloud<Normal>::ConstPtr getSourceNormals() const { return normals_; }

  /** \brief The 2D box of the object in the target's image (pixels used). */
  void setBox(const hocp::Box& box)
  {
    box_ = box;
    has_box_ = true;
  }
  /** \brief Forgets the box set by setBox(). */
  void clearBox() { has_box_ = false; }
  /** \brief Intrinsics of the target; without them they are fitted to the organized target. */
  void setIntrinsics(const hocp::Intrinsics& K)
  {
    K_ = K;
    has_K_ = true;
  }
  /** \brief The object's diameter (metres), which the distances scale with; without it, the
   *  diagonal of the source's bounding box. */
  void setDiameter(double d) { diameter_ = d; }
  /** \brief The refinement's options (point budgets, distances, iterations). */
  void setOptions(const hocp::ProjectiveIcpOptions& o) { options_ = o; }
  /** \brief The refinement's options. */
  const hocp::ProjectiveIcpOptions& getOptions() const { return options_; }
  /** \brief The score's options. */
  void setScoreOptions(const hocp::OcclusionScoreOptions& o) { score_options_ = o; }

  /** \brief How the last align() went: steps, pairs, residual, strict convergence. */
  const hocp::ProjectiveIcpResult& getResult() const { return result_; }
  /** \brief The occlusion-aware score of the last align()'s pose and its counts. */
  const hocp::OcclusionScore& getScore() const { return score_; }
  /** \brief Why the last align() did not converge (empty if it did). */
  const std::string& getFailureReason() const { return failure_; }

protected:
  /** \brief Refines `guess` (pcl::Registration::align). */
  void computeTransformation(PointCloudSource& output, const Matrix4& guess) override;

private:
  PointCloud<Normal>::ConstPtr normals_;
  hocp::Box box_;
  bool has_box_ = false;
  hocp::Intrinsics K_;
  bool has_K_ = false;
  double diameter_ = 0;
  hocp::ProjectiveIcpOptions options_;
  hocp::OcclusionScoreOptions score_options_;
  hocp::ProjectiveIcpResult result_;
  hocp::OcclusionScore score_;
  std::string failure_;
};

} // namespace pcl

#ifdef PCL_NO_PRECOMPILE
#include <hocp/registration/impl/projective_icp_registration.hpp>
#else
extern template class pcl::ProjectiveIcpRegistration<pcl::PointXYZ>;
extern template class pcl::ProjectiveIcpRegistration<pcl::PointXYZRGB>;
extern template class pcl::ProjectiveIcpRegistration<pcl::PointXYZRGBA>;
#endif
