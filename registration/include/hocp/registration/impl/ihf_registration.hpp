#pragma once
#include <hocp/registration/ihf_registration.h>

#include <pcl/common/transforms.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

namespace pcl {

template <typename PointSource, typename PointTarget, typename Scalar>
void IterativeHoughForestRegistration<PointSource, PointTarget, Scalar>::computeTransformation(PointCloudSource& output,
                                                                                               const Matrix4& guess)
{
  this->converged_ = false;
  this->final_transformation_ = guess;
  this->transformation_ = Matrix4::Identity();
  result_ = hocp::IhfResult{};
  pool_.clear();
  failure_.clear();
  convergence_state_ = ConvergenceState::CONVERGENCE_CRITERIA_NOT_CONVERGED;
  auto fail = [&](const std::string& why) {
    result_.ok = false;
    result_.error = failure_ = why;
    PCL_ERROR("[pcl::%s::computeTransformation] %s\n", this->getClassName().c_str(), why.c_str());
    pcl::transformPointCloud(*this->input_, output, this->final_transformation_);
  };
  if (!forest_)
    return fail("no forest: call setForest() or loadForest() first");
  const auto& target = *this->target_;
  if (!target.isOrganized() || std::size_t(target.width) * target.height != target.size())
    return fail("the target cloud must be organized (width x height image of points)");
  const std::vector<Eigen::Vector3f> pts = hocp::detail::pointsOf(target);
  hocp::Intrinsics K = K_;
  try {
    if (!has_K_)
      K = hocp::fitIntrinsics(pts, int(target.width), int(target.height));
  }
  catch (const std::exception& e) {
    return fail(std::string(e.what()) + "; call setIntrinsics()");
  }
  // The box: the one given, else the source's projection under the guess (the identity is
  // a guess too, as for ICP), else, when that puts the source at or behind the camera, the
  // whole image.
  hocp::Box box{0, 0, int(target.width), int(target.height)};
  if (has_box_)
    box = box_;
  else {
    hocp::Pose at;
    at.matrix() = guess.template cast<double>();
    const hocp::Box projected = hocp::projectedBox(hocp::detail::pointsOf(*this->input_), at, K, 0.1);
    if (!projected.empty())
      box = projected;
  }
  if (this->max_iterations_ != options_.iterations) // set through pcl::Registration
    setIterations(this->max_iterations_);
  try {
    if (!estimator_) {
      hocp::IhfOptions o = options_;
      if (!refine_ || !samples_) { // only the refined pool uses them
        o.depth_seeds = 0;
        o.iterate_below = 0;
      }
      estimator_ = std::make_shared<const hocp::IhfEstimator>(forest_, o);
    }
  }
  catch (const std::exception& e) { // a forest that does not fit the options
    return fail(e.what());
  }
  const hocp::PointsView view = hocp::PointsView::of(pts, int(target.width), int(target.height));
  result_ = estimator_->estimate(view, K, box);
  // (A box over the whole target is no coarse box: only its depth can be judged.)
  const bool whole_target = box.width == int(target.width) && box.height == int(target.height);
  if (!result_.warning.empty() && !(whole_target && result_.warning.rfind("the box", 0) == 0))
    PCL_WARN("[pcl::%s::computeTransformation] %s\n", this->getClassName().c_str(), result_.warning.c_str());
  if (!result_.ok)
    return fail(result_.error);
  // With the refinement, the held-back iterations and seeds run when the pool scores low
  // (IhfOptions::iterate_below, seed_below), on the same points.
  if (refine_ && samples_)
    pool_ = estimator_->refine(hocp::pointsToDepth(pts, int(target.width), int(target.height)), K, box, *samples_,
                               forest_->info.diameter, pool_options_, result_, &view);
  this->nr_iterations_ = int(result_.iterations.size()) - 1; // the refinement iterations
  // A visualiser registered as for ICP sees each iteration's hypothesis (no pairs: the
  // forest votes, it does not pair points).
  if (this->update_visualizer_) {
    PointCloudSource posed;
    for (const auto& it : result_.iterations) {
      pcl::transformPointCloud(*this->input_, posed, Matrix4(it.pose.matrix().template cast<Scalar>()));
      this->update_visualizer_(posed, pcl::Indices{}, *this->target_, pcl::Indices{});
    }
  }
  const hocp::Pose pose = pool_.empty() ? result_.pose : pool_.front().pose;
  this->final_transformation_ = pose.matrix().template cast<Scalar>();
  this->transformation_ = this->final_transformation_;
  setConvergence();
  pcl::transformPointCloud(*this->input_, output, this->final_transformation_);
}

template <typename PointSource, typename PointTarget, typename Scalar>
void IterativeHoughForestRegistration<PointSource, PointTarget, Scalar>::setConvergence()
{
  switch (result_.stop) {
  case hocp::IhfStop::Converged:
  case hocp::IhfStop::HeldBack: // (iteration 0's refined pose fit: the iterations were not needed)
    convergence_state_ = ConvergenceState::CONVERGENCE_CRITERIA_TRANSFORM;
    break;
  case hocp::IhfStop::Iterations:
    convergence_state_ = failure_after_max_iter_ ? ConvergenceState::CONVERGENCE_CRITERIA_FAILURE_AFTER_MAX_ITERATIONS
                                                 : ConvergenceState::CONVERGENCE_CRITERIA_ITERATIONS;
    if (failure_after_max_iter_)
      failure_ = "the crop had not settled after the maximum " + std::to_string(this->max_iterations_) +
                 " iterations (setFailureAfterMaximumIterations)";
    break;
  case hocp::IhfStop::Lost:
    convergence_state_ = ConvergenceState::CONVERGENCE_CRITERIA_NO_CORRESPONDENCES;
    failure_ = "a refinement iteration found no hypothesis, or its hypothesis left the view, after " +
               std::to_string(result_.iterations.size()) + " iteration(s); the pose is the best of those";
    break;
  case hocp::IhfStop::Failed:
    convergence_state_ = ConvergenceState::CONVERGENCE_CRITERIA_NOT_CONVERGED;
    break;
  }
  this->converged_ = convergence_state_ == ConvergenceState::CONVERGENCE_CRITERIA_TRANSFORM ||
                     convergence_state_ == ConvergenceState::CONVERGENCE_CRITERIA_ITERATIONS;
}

} // namespace pcl
