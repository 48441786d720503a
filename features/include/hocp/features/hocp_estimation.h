#pragma once
// pcl::HoCPEstimation: the Histogram of Control Points (Sahin et al., IROS 2016) as a
// pcl::Feature. A thin wrapper over the plain C++ core in <hocp/features/hocp.h>.
#include <hocp/features/hocp.h>
#include <hocp/features/point_types.h>

#include <pcl/features/feature.h>
#include <pcl/point_types.h>

#include <string>

namespace pcl {

/** \brief HoCPEstimation computes one HoCP descriptor per index of the input cloud.
 *
 * The whole input cloud (its finite points, after the optional depth gate) is normalised
 * into the unit cube (scale s) and described by its active control lattice at resolution
 * N; each index is a patch centre; the patch is the window of side w = round(g N ext)
 * around it and its descriptor counts the active control points of the window in
 * d = PointOutT::descriptorSize() log-polar bins. An index whose point is not finite, was
 * removed by the depth gate or fell outside the unit cube gets a NaN descriptor and the
 * output's is_dense is false. No search method or radius is used: the neighbourhood is the
 * lattice window (setKSearch / setRadiusSearch are ignored, with a PCL_WARN).
 *
 * As in PCL's features, setSearchSurface() gives the cloud the neighbourhoods come from:
 * the surface is normalised and its lattice built, and each input point (at the indices) is
 * a centre in the surface's unit cube; a centre the surface's normalisation would not keep
 * (outside the cube, removed by the depth gate) gets a NaN descriptor. Without a surface
 * the input is its own. An input point that is also a surface point gets the descriptor it
 * has when the surface is the input.
 *
 * Without indices, every point is a centre (one descriptor per point, as in PCL); with
 * setPatchStride(k > 1) and no indices, the centres are the kept points of an organized
 * cloud on every k-th row and column (with a search surface: the finite input points
 * there, NaN where the depth gate removes them), and getIndices() returns them after
 * compute().
 *
 * On failure (bad option, empty or all-NaN input, stride on an unorganized cloud) compute()
 * prints PCL_ERROR, returns an empty output and getLastError() tells why.
 *
 * Instantiated in the library for PointXYZ, PointXYZI, PointXYZRGB, PointXYZRGBA and
 * PointNormal; for other inputs define PCL_NO_PRECOMPILE before including this header, or
 * include <hocp/features/impl/hocp_estimation.hpp>, as with PCL's own classes.
 */
template <typename PointInT, typename PointOutT = pcl::HoCPSignature256>
class HoCPEstimation : public Feature<PointInT, PointOutT> {
public:
  using Ptr = shared_ptr<HoCPEstimation<PointInT, PointOutT>>;            ///< shared pointer
  using ConstPtr = shared_ptr<const HoCPEstimation<PointInT, PointOutT>>; ///< shared pointer to const
  using Feature<PointInT, PointOutT>::feature_name_;
  using Feature<PointInT, PointOutT>::getClassName;
  using Feature<PointInT, PointOutT>::input_;
  using Feature<PointInT, PointOutT>::indices_;
  using Feature<PointInT, PointOutT>::fake_indices_;
  using Feature<PointInT, PointOutT>::surface_;
  using Feature<PointInT, PointOutT>::fake_surface_;
  using PointCloudOut = typename Feature<PointInT, PointOutT>::PointCloudOut; ///< the descriptors

  static constexpr int kDimension = PointOutT::descriptorSize(); ///< d
  static_assert(kDimension == 128 || kDimension == 256 || kDimension == 512,
                "HoCPEstimation: PointOutT must have 128, 256 or 512 bins (pcl::HoCPSignature*)");

  HoCPEstimation();

  /** \brief Set the IBS resolution N (lattice cells per side of the unit cube, >= 2). */
  void setResolution(int N) { core_.normalization.N = N; }
  /** \brief The IBS resolution N. */
  int getResolution() const { return core_.normalization.N; }
  /** \brief Set the patch size g in (0, 1] (window side relative to the normalised extent). */
  void setPatchSize(double g) { core_.hocp.g = g; }
  /** \brief The patch size g. */
  double getPatchSize() const { return core_.hocp.g; }
  /** \brief The descriptor dimension d, fixed by PointOutT (128, 256 or 512). */
  int getDimension() const { return kDimension; }
  /** \brief Set the scale factor s_i (> 0; 1 at test time, 2^(i/4) in training). */
  void setScale(double s) { core_.normalization.scale = s; }
  /** \brief The scale factor s_i. */
  double getScale() const { return core_.normalization.scale; }
  /** \brief Set the model diameter Phi (metres) used by the depth gate. */
  void setModelDiameter(double phi) { core_.normalization.phi = phi; }
  /** \brief The model diameter Phi (metres). */
  double getModelDiameter() const { return core_.normalization.phi; }
  /** \brief Enable the depth gate |z - median z| < Phi (default on; needs the diameter). */
  void setDepthGate(bool on) { core_.normalization.depth_gate = on; }
  /** \brief Whether the depth gate is on. */
  bool getDepthGate() const { return core_.normalization.depth_gate; }
  /** \brief Set how the points are centred before scaling (default: their mean). */
  void setCentreMode(hocp::CentreMode m) { core_.normalization.centre = m; }
  /** \brief How the points are centred. */
  hocp::CentreMode getCentreMode() const { return core_.normalization.centre; }
  /** \brief Set how the window side follows the scale (default: the paper's). */
  void setWindowMode(hocp::WindowMode m) { core_.hocp.window = m; }
  /** \brief How the window side follows the scale. */
  hocp::WindowMode getWindowMode() const { return core_.hocp.window; }
  /** \brief Set which depths of the window a patch keeps (default: a cube). */
  void setDepthRange(hocp::DepthRange m) { core_.hocp.depth_range = m; }
  /** \brief Which depths of the window a patch keeps. */
  hocp::DepthRange getDepthRange() const { return core_.hocp.depth_range; }
  /** \brief Set the outer shell radius rule (default: fixed w / sqrt(2)). */
  void setRMaxMode(hocp::RMaxMode m) { core_.hocp.r_max = m; }
  /** \brief The outer shell radius rule. */
  hocp::RMaxMode getRMaxMode() const { return core_.hocp.r_max; }
  /** \brief Keep each patch's member list (see getPatches()); default false here. */
  void setKeepMembers(bool on) { core_.hocp.keep_members = on; }
  /** \brief Whether member lists are kept. */
  bool getKeepMembers() const { return core_.hocp.keep_members; }
  /** \brief Centres on every k-th row and column when no indices are given (k >= 1). */
  void setPatchStride(int k) { stride_ = k; }
  /** \brief The patch stride k. */
  int getPatchStride() const { return stride_; }

  /** \brief Why the last compute() failed (empty if it did not). */
  const std::string& getLastError() const { return last_error_; }
  /** \brief The core's state after compute(): normalisation, lattice, patches. */
  const hocp::NormalizedCloud& getNormalizedCloud() const { return core_.cloud(); }
  /** \brief The active control lattice after compute(). */
  const hocp::ActiveLattice& getActiveLattice() const { return core_.lattice(); }
  /** \brief The patches after compute() (members only with setKeepMembers(true)). */
  const hocp::PatchSet& getPatches() const { return core_.patches(); }

protected:
  /** \brief Checks the options and the input, normalises it (no search tree is built). */
  bool initCompute() override;
  /** \brief One descriptor per index. */
  void computeFeature(PointCloudOut& output) override;

private:
  bool fail(const std::string& why);
  /// The input is its own surface: centres are its kept points (no setSearchSurface()).
  bool describesSurface() const { return surface_ == input_; }
  /// The finite input points on every stride_-th row and column (organized input).
  void finitePointsByStride(std::vector<int>& pixels) const;
  hocp::HoCPComputer core_;
  int stride_ = 1;
  std::string last_error_;
};

} // namespace pcl

#ifdef PCL_NO_PRECOMPILE
#include <hocp/features/impl/hocp_estimation.hpp>
#else
#define HOCP_EXTERN_ESTIMATION(IN)                                                                                     \
  extern template class pcl::HoCPEstimation<IN, pcl::HoCPSignature128>;                                                \
  extern template class pcl::HoCPEstimation<IN, pcl::HoCPSignature256>;                                                \
  extern template class pcl::HoCPEstimation<IN, pcl::HoCPSignature512>;
HOCP_EXTERN_ESTIMATION(pcl::PointXYZ)
HOCP_EXTERN_ESTIMATION(pcl::PointXYZI)
HOCP_EXTERN_ESTIMATION(pcl::PointXYZRGB)
HOCP_EXTERN_ESTIMATION(pcl::PointXYZRGBA)
HOCP_EXTERN_ESTIMATION(pcl::PointNormal)
#undef HOCP_EXTERN_ESTIMATION
#endif
