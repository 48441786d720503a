#pragma once
// Template bodies of pcl::HoCPEstimation.
#include <hocp/features/hocp_estimation.h>

#include <limits>
#include <numeric>

template <typename PointInT, typename PointOutT>
pcl::HoCPEstimation<PointInT, PointOutT>::HoCPEstimation()
{
  feature_name_ = "HoCPEstimation";
  core_.hocp.d = kDimension;
  core_.hocp.keep_members = false;
}

template <typename PointInT, typename PointOutT>
bool pcl::HoCPEstimation<PointInT, PointOutT>::fail(const std::string& why)
{
  last_error_ = why;
  PCL_ERROR("[pcl::%s::compute] %s\n", getClassName().c_str(), why.c_str());
  return false;
}

template <typename PointInT, typename PointOutT>
void pcl::HoCPEstimation<PointInT, PointOutT>::finitePointsByStride(std::vector<int>& pixels) const
{
  pixels.clear();
  for (std::uint32_t v = 0; v < input_->height; v += std::uint32_t(stride_))
    for (std::uint32_t u = 0; u < input_->width; u += std::uint32_t(stride_)) {
      const std::size_t i = std::size_t(v) * input_->width + u;
      if ((*input_)[i].getVector3fMap().allFinite())
        pixels.push_back(int(i));
    }
}

template <typename PointInT, typename PointOutT>
bool pcl::HoCPEstimation<PointInT, PointOutT>::initCompute()
{
  last_error_.clear();
  // Not Feature::initCompute: HoCP needs no search tree or radius.
  if (!PCLBase<PointInT>::initCompute())
    return fail("init failed (no input cloud?)");
  if (!surface_) {
    fake_surface_ = true;
    surface_ = input_;
  }
  // A PCL feature's neighbourhood is k or a radius; HoCP's is the patch window (g).
  if (this->k_ != 0 || this->search_radius_ != 0)
    PCL_WARN("[pcl::%s::compute] setKSearch / setRadiusSearch do not apply: the patch size g "
             "(setPatchSize) sets the neighbourhood\n",
             getClassName().c_str());
  std::string why;
  try {
    if (input_->empty())
      throw hocp::Error("the input cloud is empty");
    core_.hocp.d = kDimension;
    core_.normalization.validate();
    core_.hocp.validate();
    if (stride_ < 1)
      throw hocp::Error("patch stride " + std::to_string(stride_) + " must be >= 1");
    if (surface_->empty())
      throw hocp::Error("the search surface is empty");
    // The lattice comes from the surface (the input itself unless setSearchSurface() gave
    // another cloud); the centres are the input's points. Organized as PCL means it.
    const bool organized = surface_->isOrganized();
    const hocp::PointsView view(&(*surface_)[0].x, surface_->size(), sizeof(PointInT) / sizeof(float),
                                organized ? int(surface_->width) : 0, organized ? int(surface_->height) : 0);
    if (fake_indices_ && stride_ > 1 && !input_->isOrganized())
      throw hocp::Error("patch centres by stride need an organized cloud (width x height); got " +
                        std::to_string(input_->width) + " x " + std::to_string(input_->height));
    core_.prepare(view);
    // Without user indices the centres are every point, or the stride's. They are written
    // whole each time: PCLBase refills only the tail of fake indices whose size changed,
    // which would keep an earlier stride's centres at the front.
    if (fake_indices_) {
      if (stride_ > 1) {
        std::vector<int> pixels;
        if (describesSurface())
          hocp::centresByStride(core_.cloud(), stride_, pixels);
        else
          finitePointsByStride(pixels);
        indices_->assign(pixels.begin(), pixels.end());
      }
      else {
        indices_->resize(input_->size());
        std::iota(indices_->begin(), indices_->end(), 0);
      }
    }
  }
  catch (const hocp::Error& e) {
    why = e.what();
  }
  if (why.empty())
    return true;
  this->deinitCompute(); // the one undo: the fake surface and PCLBase's state
  return fail(why);
}

template <typename PointInT, typename PointOutT>
void pcl::HoCPEstimation<PointInT, PointOutT>::computeFeature(PointCloudOut& output)
{
  try {
    if (describesSurface()) {
      core_.computePrepared(std::vector<int>(indices_->begin(), indices_->end()));
    }
    else {
      // An index outside the input gets a NaN centre (an invalid patch), as without a surface.
      std::vector<Eigen::Vector3f> centres(indices_->size(),
                                           Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
      for (std::size_t i = 0; i < indices_->size(); ++i) {
        const auto index = (*indices_)[i];
        if (index >= 0 && std::size_t(index) < input_->size())
          centres[i] = (*input_)[std::size_t(index)].getVector3fMap();
      }
      core_.computePreparedAt(centres);
    }
  }
  catch (const hocp::Error& e) {
    fail(e.what());
    output.width = output.height = 0;
    output.clear();
    return;
  }
  const hocp::PatchSet& P = core_.patches();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  bool dense = true;
  for (std::size_t i = 0; i < indices_->size(); ++i) {
    float* h = output[i].histogram;
    if (!P.valid[i]) {
      std::fill(h, h + kDimension, nan);
      dense = false;
      continue;
    }
    std::copy(P.histogram(i), P.histogram(i) + kDimension, h);
  }
  output.is_dense = dense;
}
