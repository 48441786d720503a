#include <hocp/refine/projective_icp.h>

#include "visible_samples.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

namespace hocp {

ProjectiveIcpResult refineProjective(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                     const Intrinsics& K, const Box& box, const Pose& initial,
                                     const ProjectiveIcpOptions& o)
{
  ProjectiveIcpResult res;
  res.pose = initial;
  if (!(diameter > 0) || depth.width != K.width || depth.height != K.height || !initial.matrix().allFinite())
    return res;
  const Box b = box.clipped(depth.width, depth.height);
  // Convergence is judged by how far the object's centre moves: the step rotates about the
  // camera, so its translation alone also holds the lever arm of the rotation.
  const Eigen::Vector3d centre = detail::sampleCentre(model);
  std::vector<detail::VisibleSample> visible;
  std::vector<float> grid;
  Pose T = initial;
  for (int it = 0; it < o.max_iterations; ++it) {
    detail::visibleSamples(model, T, K, diameter, visible, grid);
    const int budget = std::max(1, it < o.coarse_iterations ? o.coarse_points : o.fine_points);
    const std::size_t stride = std::max<std::size_t>(1, visible.size() / std::size_t(budget));
    const double max_dist = std::max(o.min_distance, o.max_distance * std::pow(0.7, it)) * diameter;
    const double huber = o.huber * diameter;
    const bool coarse = it < o.coarse_iterations;
    const int window = coarse ? std::max(0, o.coarse_window) : 0, window_step = std::max(1, o.window_step);
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    int pairs = 0;
    double rss = 0, wsum = 0;
    for (std::size_t i = 0; i < visible.size(); i += stride) {
      const detail::VisibleSample& s = visible[i];
      Eigen::Vector3d diff = Eigen::Vector3d::Zero(); // set with best below
      double best = std::numeric_limits<double>::infinity();
      for (int dy = -window; dy <= window; dy += window_step)
        for (int dx = -window; dx <= window; dx += window_step) {
          const int x = s.x + dx, y = s.y + dy;
          if (x < b.x || y < b.y || x >= b.x + b.width || y >= b.y + b.height)
            continue;
          const float z = depth(x, y);
          if (!(z > 0) || !std::isfinite(z))
            continue;
          const Eigen::Vector3d d = s.point - K.backproject(x, y, z);
          if (d.squaredNorm() < best) {
            best = d.squaredNorm();
            diff = d;
          }
        }
      if (!(best <= max_dist * max_dist))
        continue;
      const double r = s.normal.dot(diff);
      const double w = std::abs(r) <= huber ? 1.0 : huber / std::abs(r);
      Eigen::Matrix<double, 6, 1> J;
      J << s.point.cross(s.normal), s.normal; // d r / d (rotation, translation), left perturbation
      A.noalias() += w * J * J.transpose();
      g.noalias() += w * r * J;
      rss += w * r * r;
      wsum += w;
      ++pairs;
    }
    res.pairs = pairs;
    if (pairs < o.min_pairs)
      break;
    res.rms = std::sqrt(rss / std::max(wsum, 1e-12));
    A.diagonal().array() += 1e-9 * A.trace() + 1e-12; // a flat patch leaves a direction free
    const Eigen::Matrix<double, 6, 1> x = A.ldlt().solve(-g);
    if (!x.allFinite())
      break;
    const Eigen::Vector3d w = x.head<3>(), dt = x.tail<3>();
    Pose step = Pose::Identity();
    const double angle = w.norm();
    if (angle > 0)
      step.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
    step.translation() = dt;
    const Eigen::Vector3d c = T * centre;
    T = step * T;
    res.pose = T;
    res.iterations = it + 1;
    const double moved = (step * c - c).norm();
    if (angle * 180.0 / M_PI < o.converged_rotation_deg && moved < o.converged_translation * diameter) {
      res.converged = true;
      break;
    }
  }
  return res;
}

} // namespace hocp
