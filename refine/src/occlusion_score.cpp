#include <hocp/refine/occlusion_score.h>

#include "visible_samples.h"

#include <algorithm>
#include <cmath>

namespace hocp {

namespace {

/** The intersection over union of the bounding box of every sample of `model` projected
 *  at `pose` and the core of `box` (pixel edges: pixel i covers [i, i + 1)), both inside the
 *  w x h image. The core is the box with each side moved in by its margin, except a side on
 *  the image's border: the box was clipped there, and the object may go on beyond it.
 *  0 when a sample is at or behind the camera. */
double boxFit(const SurfaceSamples& model, const Pose& pose, const Intrinsics& K, const Box& box, double margin, int w,
              int h)
{
  if (model.points.empty() || box.empty())
    return 0;
  const Eigen::Matrix3d R = pose.linear();
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Vector2d to_edges = Eigen::Vector2d::Constant(0.5 - K.pixel_center);
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(HUGE_VAL), hi = -lo;
  for (const Eigen::Vector3f& p : model.points) {
    const Eigen::Vector3d c = R * p.cast<double>() + t;
    if (!(c.z() > 0))
      return 0;
    const Eigen::Vector2d e = K.project(c) + to_edges;
    lo = lo.cwiseMin(e), hi = hi.cwiseMax(e);
  }
  const Eigen::Vector2d image(w, h);
  lo = lo.cwiseMax(0.0), hi = hi.cwiseMin(image);
  const Eigen::Vector2d b0(box.x, box.y), b1(box.x + box.width, box.y + box.height);
  const Eigen::Vector2d inset = (b1 - b0) * (margin / (1.0 + 2.0 * margin));
  Eigen::Vector2d c0, c1;
  for (int a = 0; a < 2; ++a) {
    c0[a] = b0[a] <= 0 ? 0.0 : b0[a] + inset[a];
    c1[a] = b1[a] >= image[a] ? image[a] : b1[a] - inset[a];
  }
  const Eigen::Vector2d overlap = (hi.cwiseMin(c1) - lo.cwiseMax(c0)).cwiseMax(0.0);
  const double inter = overlap.prod();
  const double uni = (hi - lo).cwiseMax(0.0).prod() + (c1 - c0).prod() - inter;
  return uni > 0 ? inter / uni : 0;
}

} // namespace

OcclusionScore scoreOcclusionAware(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                   const Intrinsics& K, const Box& box, const Pose& pose,
                                   const OcclusionScoreOptions& o)
{
  OcclusionScore s;
  if (!(diameter > 0) || depth.width != K.width || depth.height != K.height || !pose.matrix().allFinite())
    return s;
  const Box b = box.clipped(depth.width, depth.height);
  std::vector<detail::VisibleSample> visible;
  std::vector<float> grid;
  detail::visibleSamples(model, pose, K, diameter, visible, grid);
  s.visible = int(visible.size());
  const double tol = o.tolerance * diameter;
  for (const auto& v : visible) {
    if (v.x < b.x || v.y < b.y || v.x >= b.x + b.width || v.y >= b.y + b.height)
      continue; // not seen: outside the crop
    const float z = depth(v.x, v.y);
    const double zm = v.point.z();
    if (z < 0)
      ++s.occluded; // marked as no evidence either way (a removed plane, another instance)
    else if (!(z > 0) || !std::isfinite(z))
      ++s.conflicts; // nothing measured where the model should be seen
    else if (std::abs(double(z) - zm) <= tol)
      ++s.inliers;
    else if (double(z) < zm - tol)
      ++s.occluded; // something in front: neither for nor against
    else
      ++s.conflicts; // the scene is behind: the model would float in free space
  }
  const int seen = s.inliers + s.conflicts;
  if (seen == 0 || s.visible == 0)
    return s;
  s.inlier_fraction = double(s.inliers) / double(seen);
  s.seen_fraction = double(seen) / double(s.visible);
  s.score = s.inlier_fraction * std::pow(s.seen_fraction, o.seen_weight);
  if (o.box_margin >= 0) {
    s.box_fit = boxFit(model, pose, K, b, o.box_margin, depth.width, depth.height);
    s.score *= std::pow(s.box_fit, o.box_weight);
  }
  return s;
}

} // namespace hocp
