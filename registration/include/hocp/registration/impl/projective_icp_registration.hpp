#pragma once
#include <hocp/registration/projective_icp_registration.h>

#include <pcl/common/transforms.h>

#include <cmath>
#include <vector>

namespace pcl {

template <typename PointT, typename Scalar>
void ProjectiveIcpRegistration<PointT, Scalar>::computeTransformation(PointCloudSource& output, const Matrix4& guess)
{
  this->converged_ = false;
  this->final_transformation_ = guess;
  this->transformation_ = Matrix4::Identity();
  result_ = hocp::ProjectiveIcpResult{};
  score_ = hocp::OcclusionScore{};
  failure_.clear();
  auto fail = [&](const std::string& why) {
    failure_ = why;
    PCL_ERROR("[pcl::%s::computeTransformation] %s\n", this->getClassName().c_str(), why.c_str());
    pcl::transformPointCloud(*this->input_, output, this->final_transformation_);
  };
  const auto& target = *this->target_;
  if (!target.isOrganized() || std::size_t(target.width) * target.height != target.size())
    return fail("the target cloud must be organized (width x height image of points)");
  if (!guess.allFinite())
    return fail("the guess is not finite");
  if (!normals_ || normals_->size() != this->input_->size())
    return fail("the source needs one normal per point (setSourceNormals()): " +
                std::to_string(normals_ ? normals_->size() : 0) + " normals for " +
                std::to_string(this->input_->size()) + " points");
  hocp::SurfaceSamples samples;
  Eigen::AlignedBox3f bounds;
  for (std::size_t i = 0; i < this->input_->size(); ++i) {
    const PointT& p = (*this->input_)[i];
    const Normal& q = (*normals_)[i];
    const Eigen::Vector3f x(p.x, p.y, p.z), n(q.normal_x, q.normal_y, q.normal_z);
    if (!x.allFinite() || !n.allFinite() || !(n.norm() > 0.5f))
      continue;
    samples.points.push_back(x);
    samples.normals.push_back(n.normalized());
    bounds.extend(x);
  }
  if (samples.points.size() < 20)
    return fail("the source has " + std::to_string(samples.points.size()) +
                " points with a normal (at least 20 are needed: the model's surface samples with normals)");
  const double diameter = diameter_ > 0 ? diameter_ : double(bounds.diagonal().norm());
  const std::vector<Eigen::Vector3f> pts = hocp::detail::pointsOf(target);
  hocp::Intrinsics K = K_;
  try {
    if (!has_K_) {
      try {
        K = hocp::fitIntrinsics(pts, int(target.width), int(target.height));
      }
      catch (const hocp::Error& e) {
        throw hocp::Error(std::string(e.what()) + "; call setIntrinsics()");
      }
    }
    K.validate();
    if (K.width != int(target.width) || K.height != int(target.height))
      throw hocp::Error("the intrinsics are for a " + std::to_string(K.width) + " x " + std::to_string(K.height) +
                        " image, the target is " + std::to_string(target.width) + " x " +
                        std::to_string(target.height));
  }
  catch (const std::exception& e) {
    return fail(e.what());
  }
  hocp::Pose start;
  start.matrix() = guess.template cast<double>();
  // The box: the one given, else the source's projection at the guess, else the whole image.
  hocp::Box box = box_;
  if (!has_box_) {
    box = hocp::projectedBox(samples.points, start, K, 0.1);
    if (box.empty())
      box = hocp::Box{0, 0, int(target.width), int(target.height)};
  }
  const hocp::DepthImage depth = hocp::pointsToDepth(pts, int(target.width), int(target.height));
  result_ = hocp::refineProjective(samples, diameter, depth, K, box, start, options_);
  if (result_.iterations == 0)
    return fail("too few pairs between the source under the guess and the target (" + std::to_string(result_.pairs) +
                "): the guess is far off, or the box holds no depth");
  score_ = hocp::scoreOcclusionAware(samples, diameter, depth, K, box, result_.pose, score_options_);
  this->final_transformation_ = result_.pose.matrix().template cast<Scalar>();
  this->transformation_ = this->final_transformation_ * guess.inverse();
  this->converged_ = true;
  pcl::transformPointCloud(*this->input_, output, this->final_transformation_);
}

} // namespace pcl
