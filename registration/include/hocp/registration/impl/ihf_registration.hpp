#pragma once
#include <hocp/registration/ihf_registration.h>

#include <pcl/common/transforms.h>

#include <cmath>
#include <vector>

namespace hocp::detail {
/** \brief Intrinsics that make an organized cloud's points project onto their pixels
 *  (least squares over the valid points; pixel_center 0). Throws if under-determined. */
Intrinsics fitIntrinsics(const std::vector<Eigen::Vector3f>& organized, int width, int height);
} // namespace hocp::detail

namespace pcl {

template <typename PointSource, typename PointTarget, typename Scalar>
void IterativeHoughForestRegistration<PointSource, PointTarget, Scalar>::computeTransformation(
    PointCloudSource& output, const Matrix4& guess)
{
  this->converged_ = false;
  this->final_transformation_ = guess;
  this->transformation_ = Matrix4::Identity();
  result_ = hocp::IhfResult{};
  auto fail = [&](const std::string& why) {
    result_.ok = false;
    result_.error = why;
    PCL_ERROR("[pcl::%s::computeTransformation] %s\n", this->getClassName().c_str(), why.c_str());
    pcl::transformPointCloud(*this->input_, output, this->final_transformation_);
  };
  if (!forest_)
    return fail("no forest: call setForest() or loadForest() first");
  const auto& target = *this->target_;
  if (!target.isOrganized())
    return fail("the target cloud must be organized (width x height image of points)");
  std::vector<Eigen::Vector3f> pts(target.size());
  for (std::size_t i = 0; i < target.size(); ++i) {
    const auto& p = target[i];
    pts[i] = Eigen::Vector3f(p.x, p.y, p.z);
  }
  hocp::Intrinsics K = K_;
  try {
    if (!has_K_)
      K = hocp::detail::fitIntrinsics(pts, int(target.width), int(target.height));
  }
  catch (const std::exception& e) {
    return fail(e.what());
  }
  hocp::Box box{0, 0, int(target.width), int(target.height)};
  if (has_box_)
    box = box_;
  else if (guess != Matrix4::Identity() && !this->input_->empty()) {
    // The source under the guess, projected: its bounding box enlarged by 10%.
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (const auto& p : *this->input_) {
      const Eigen::Vector4d q = guess.template cast<double>() * Eigen::Vector4d(p.x, p.y, p.z, 1.0);
      if (!(q.z() > 0))
        continue;
      const Eigen::Vector2d uv = K.project(q.head<3>());
      x0 = std::min(x0, uv.x());
      y0 = std::min(y0, uv.y());
      x1 = std::max(x1, uv.x());
      y1 = std::max(y1, uv.y());
    }
    if (x1 > x0) {
      const double mx = 0.1 * (x1 - x0), my = 0.1 * (y1 - y0);
      box = hocp::Box{int(std::floor(x0 - mx)), int(std::floor(y0 - my)), int(std::ceil(x1 - x0 + 2 * mx)),
                      int(std::ceil(y1 - y0 + 2 * my))};
    }
  }
  const hocp::IhfEstimator estimator(forest_, options_);
  result_ = estimator.estimate(hocp::PointsView::of(pts, int(target.width), int(target.height)), K, box);
  if (!result_.ok)
    return fail(result_.error);
  this->final_transformation_ = result_.pose.matrix().template cast<Scalar>();
  this->transformation_ = this->final_transformation_;
  this->converged_ = true;
  pcl::transformPointCloud(*this->input_, output, this->final_transformation_);
}

} // namespace pcl
