#pragma once
// pcl::IterativeHoughForestRegistration: the iterative Hough forest as a pcl::Registration,
// so that a pipeline that used ICP or PPF switches with a forest file and one setter:
//
//   pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ> ihf;
//   ihf.loadForest("driller.ihf");
//   ihf.setInputSource(model_points);     // the object's points (model frame, metres)
//   ihf.setInputTarget(kinect_cloud);     // organized scene cloud (metres)
//   ihf.setBox({x, y, w, h});             // the coarse 2D box of the object
//   ihf.align(aligned);                   // aligned = model points at the found pose
//   if (ihf.hasConverged()) pose = ihf.getFinalTransformation();
//
// hasConverged() means what it means for pcl::IterativeClosestPoint (getConvergenceState()
// says which criterion held); hasFoundPose() is the forest's own success.
//
// Then chain pcl::IterativeClosestPoint with getFinalTransformation() as its guess.
#include <hocp/refine/hypothesis_pool.h>
#include <hocp/registration/ihf_estimator.h>
#include <hocp/registration/ihf_training.h>
#include <hocp/registration/kdtree_on_first_search.h>

#include <pcl/registration/default_convergence_criteria.h>
#include <pcl/registration/registration.h>

#include <algorithm>
#include <memory>
#include <string>

namespace hocp::detail {
/** \brief The x, y, z of a cloud's points. */
template <typename Point>
std::vector<Eigen::Vector3f> pointsOf(const pcl::PointCloud<Point>& cloud)
{
  std::vector<Eigen::Vector3f> out(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i)
    out[i] = Eigen::Vector3f(cloud[i].x, cloud[i].y, cloud[i].z);
  return out;
}
} // namespace hocp::detail

namespace pcl {

/** \brief The iterative Hough forest (Sahin et al., IROS 2016) as a pcl::Registration.
 *
 * The source is the object's points in the model frame (only used for the output cloud
 * and for the box from a guess); the target is an organized scene cloud in metres. align()
 * registers the forest's object in the target inside a coarse 2D box (setBox(), or the
 * projection of the source under the guess, or else the whole image) and sets
 * getFinalTransformation() to the model-to-camera pose. It never throws for bad data:
 * hasConverged() is false and getFailureReason() says why (no forest, an unorganized
 * target, an empty crop, ...). A thin wrapper over hocp::IhfEstimator.
 *
 * Convergence is ICP's (pcl::registration::DefaultConvergenceCriteria): the k iterations
 * (getMaximumIterations()) ran (CONVERGENCE_CRITERIA_ITERATIONS; a failure instead with
 * setFailureAfterMaximumIterations(true)), or clutter removal stopped changing the crop, so
 * the pose stopped changing (CONVERGENCE_CRITERIA_TRANSFORM; also when iteration 0's refined
 * pose fit and the held-back iterations were not needed, hocp::IhfStop::HeldBack). A
 * refinement iteration that finds no hypothesis, or whose hypothesis leaves the view, ends
 * the iterations unconverged (CONVERGENCE_CRITERIA_NO_CORRESPONDENCES), as ICP ends
 * without correspondences. In both unconverged cases the forest has found a pose
 * (hasFoundPose()): getFinalTransformation() is it, as ICP leaves its last estimate.
 *
 * By default the forest's hypotheses then go through the refine module's pool
 * (doc/refine.md): each refined on the target's depth by projective point-to-plane ICP and
 * ranked by the occlusion-aware score; the best is the output, getScore() is its score and
 * getPool() lists every member with its score. setRefinement(false) gives the forest's pose
 * as it is. A forest trained from a point cloud has no surface to sample: it is not refined.
 *
 * Instantiated in the library for the point types (PointXYZ, PointXYZ), (PointXYZ,
 * PointXYZRGB), (PointXYZ, PointXYZRGBA) and (PointXYZRGB, PointXYZRGB); for others define
 * PCL_NO_PRECOMPILE before including this header, or include
 * `hocp/registration/impl/ihf_registration.hpp`, as with PCL's own classes.
 */
template <typename PointSource, typename PointTarget, typename Scalar = float>
class IterativeHoughForestRegistration : public Registration<PointSource, PointTarget, Scalar> {
public:
  using Base = Registration<PointSource, PointTarget, Scalar>; ///< pcl::Registration
  using typename Base::Matrix4;
  /// ICP's convergence states (pcl::registration::DefaultConvergenceCriteria).
  using ConvergenceState = typename registration::DefaultConvergenceCriteria<Scalar>::ConvergenceState;
  using typename Base::PointCloudSource;
  using Ptr = shared_ptr<IterativeHoughForestRegistration<PointSource, PointTarget, Scalar>>; ///< shared pointer
  using ConstPtr =
      shared_ptr<const IterativeHoughForestRegistration<PointSource, PointTarget, Scalar>>; ///< shared pointer to const

  IterativeHoughForestRegistration()
  {
    this->reg_name_ = "IterativeHoughForestRegistration";
    this->max_iterations_ = options_.iterations; // PCL's maximum iterations are k
    // align() never searches the target: its k-d tree is built only if getFitnessScore() asks.
    this->setSearchMethodTarget(typename Base::KdTreePtr(new hocp::detail::KdTreeOnFirstSearch<PointTarget>));
  }

  /** \brief The object's points in the model frame (the output is them posed). PCL's own
   *  setter keeps the previous cloud when given an empty one; this one drops it, so that the
   *  next align() fails and getFailureReason() says why. */
  void setInputSource(const typename Base::PointCloudSourceConstPtr& cloud) override
  {
    if (cloud && !cloud->empty())
      return Base::setInputSource(cloud);
    this->input_.reset();
    result_ = hocp::IhfResult{};
    failure_ = "the source (model) cloud is empty: give the object's points in the model frame, e.g. "
               "getForest()->points()";
    PCL_ERROR("[pcl::%s::setInputSource] %s\n", this->getClassName().c_str(), failure_.c_str());
  }

  /** \brief Uses a trained forest (shared read-only; one forest serves many threads). */
  void setForest(std::shared_ptr<const hocp::IhfModel> forest)
  {
    forest_ = std::move(forest);
    samples_ = forest_ ? hocp::refinementSamples(*forest_) : nullptr;
    estimator_.reset();
  }
  /** \brief Loads a .ihf file. \throws hocp::Error if it is missing or damaged. */
  void loadForest(const std::string& path) { setForest(hocp::IhfModel::load(path)); }
  /** \brief The forest in use (null before setForest() / loadForest()). */
  std::shared_ptr<const hocp::IhfModel> getForest() const { return forest_; }

  /** \brief The coarse 2D box of the object in the target's image. Without one, the box
   *  is the projection of the source under the guess given to align() (the identity
   *  too, as ICP takes it), or else, when that puts the source at or behind the camera,
   *  the whole image. */
  void setBox(const hocp::Box& box)
  {
    box_ = box;
    has_box_ = true;
  }
  /** \brief Forgets the box set by setBox(). */
  void clearBox() { has_box_ = false; }

  /** \brief Intrinsics of the target. Without them they are fitted to the organized
   *  target cloud (its points project to their pixels). */
  void setIntrinsics(const hocp::Intrinsics& K)
  {
    K_ = K;
    has_K_ = true;
  }

  /** \brief Inference options (k, psi, stride, verification, ...). They replace every option:
   *  this class starts at hocp::refiningIhfOptions() (IhfOptions' defaults with the depth
   *  seeds, and the refinement iterations held back until iteration 0's refined pool scores
   *  below hocp::kRefinedIterateBelow), so change getOptions()'s copy to keep that. */
  void setOptions(const hocp::IhfOptions& o)
  {
    options_ = o;
    this->max_iterations_ = o.iterations;
    estimator_.reset();
  }
  /** \brief The inference options. */
  const hocp::IhfOptions& getOptions() const { return options_; }
  /** \brief Set k, the refinement iterations after the initial registration. */
  void setIterations(int k)
  {
    options_.iterations = k;
    this->max_iterations_ = k;
    estimator_.reset();
  }
  /** \brief PCL's name for setIterations(): the maximum iterations are k (also when set
   *  through a pcl::Registration pointer: align() reads them). */
  void setMaximumIterations(int k) { setIterations(k); }
  /** \brief Threads one align() uses, as PCL's OMP classes take them (0: every core;
   *  default 1). The pose is the same for any number (IhfOptions::threads). */
  void setNumberOfThreads(unsigned int threads)
  {
    options_.threads = int(std::min(threads, 256u));
    estimator_.reset();
  }

  /** \brief Whether the forest's hypotheses are refined and re-ranked (default true).
   *  Without refinement the estimator skips the depth seeds (IhfOptions::depth_seeds) and
   *  runs every iteration (IhfOptions::iterate_below is not used): only the refined pool
   *  can judge them. */
  void setRefinement(bool on)
  {
    refine_ = on;
    estimator_.reset();
  }
  /** \brief Whether align() refines (setRefinement()). */
  bool getRefinement() const { return refine_; }
  /** \brief The pool's options (members, turns, the ICP and the score). */
  void setPoolOptions(const hocp::PoolOptions& o) { pool_options_ = o; }
  /** \brief The pool's options. */
  const hocp::PoolOptions& getPoolOptions() const { return pool_options_; }
  /** \brief Every member of the last align()'s pool, best score first (empty when it did
   *  not refine). */
  const std::vector<hocp::PoolMember>& getPool() const { return pool_; }

  /** \brief Everything of the last align(): per-iteration history, top-k, score, times,
   *  and the reason when it did not converge. */
  const hocp::IhfResult& getResult() const { return result_; }
  /** \brief The score of the last align()'s pose (not PCL's fitness score): the
   *  occlusion-aware score when refined, else the forest's. */
  double getScore() const { return pool_.empty() ? result_.score : pool_.front().score.score; }
  /** \brief Why the last align() did not converge (empty if it did). */
  const std::string& getFailureReason() const { return failure_; }
  /** \brief Whether the last align() found a pose (the forest's own success; the pose is
   *  getFinalTransformation() even when hasConverged() is false). */
  bool hasFoundPose() const { return result_.ok; }
  /** \brief Which of ICP's convergence criteria ended the last align() (see the class
   *  description). */
  ConvergenceState getConvergenceState() const { return convergence_state_; }
  /** \brief As ICP's criteria: whether running all k iterations without the crop settling
   *  counts as not converged (default false: it converged, as in PCL). */
  void setFailureAfterMaximumIterations(bool failure) { failure_after_max_iter_ = failure; }
  /** \brief Whether k iterations without settling count as not converged. */
  bool getFailureAfterMaximumIterations() const { return failure_after_max_iter_; }

protected:
  /** \brief Runs the estimator on the target; see the class description. */
  void computeTransformation(PointCloudSource& output, const Matrix4& guess) override;

private:
  /// ICP's convergence state and hasConverged() from why the forest's iterations stopped.
  void setConvergence();

  std::shared_ptr<const hocp::IhfModel> forest_;
  hocp::Box box_;
  bool has_box_ = false;
  hocp::Intrinsics K_;
  bool has_K_ = false;
  hocp::IhfOptions options_ = hocp::refiningIhfOptions();
  /// Kept from one align() to the next while forest and options stay (its scratch memory
  /// pool serves the next target); made by the first align() after a change.
  std::shared_ptr<const hocp::IhfEstimator> estimator_;
  hocp::IhfResult result_;
  std::string failure_;
  ConvergenceState convergence_state_ = ConvergenceState::CONVERGENCE_CRITERIA_NOT_CONVERGED;
  bool failure_after_max_iter_ = false;
  bool refine_ = true;
  hocp::PoolOptions pool_options_;
  std::shared_ptr<const hocp::SurfaceSamples> samples_; ///< of the forest's mesh (null: none)
  std::vector<hocp::PoolMember> pool_;
};

} // namespace pcl

#ifdef PCL_NO_PRECOMPILE
#include <hocp/registration/impl/ihf_registration.hpp>
#else
#include <pcl/point_types.h>
extern template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ>;
extern template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZRGB>;
extern template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZRGBA>;
extern template class pcl::IterativeHoughForestRegistration<pcl::PointXYZRGB, pcl::PointXYZRGB>;
#endif
