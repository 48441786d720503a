#include <hocp/refine/occlusion_score.h>

#include "visible_samples.h"

#include <algorithm>
#include <cmath>

namespace hocp {

namespace {

/** The core of `box` in a w x h image (pixel edges: pixel i covers [i, i + 1)): the box with
 *  each side moved in by its margin, except a side on the image's border: the box was
 *  clipped there, and the object may go on beyond it (that side is not `free`). */
struct BoxCore {
  Eigen::Vector2d lo, hi;
  bool free_lo[2], free_hi[2];
};

BoxCore boxCore(const Box& box, double margin, int w, int h)
{
  const Eigen::Vector2d image(w, h);
  const Eigen::Vector2d b0(box.x, box.y), b1(box.x + box.width, box.y + box.height);
  const Eigen::Vector2d inset = (b1 - b0) * (margin / (1.0 + 2.0 * margin));
  BoxCore c;
  for (int a = 0; a < 2; ++a) {
    c.free_lo[a] = b0[a] > 0;
    c.free_hi[a] = b1[a] < image[a];
    c.lo[a] = c.free_lo[a] ? b0[a] + inset[a] : 0.0;
    c.hi[a] = c.free_hi[a] ? b1[a] - inset[a] : image[a];
  }
  return c;
}

/** What takes a projected point (K.project()) to pixel edges, where pixel i covers [i, i + 1). */
Eigen::Vector2d toPixelEdges(const Intrinsics& K) { return Eigen::Vector2d::Constant(0.5 - K.pixel_center); }

/** The pixel-edge bounds of the samples of `model` projected with R, t (every one: a subset
 *  of them bounds the object a few per cent inside); false when one is at or behind the
 *  camera. */
bool projectedBounds(const SurfaceSamples& model, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                     const Intrinsics& K, Eigen::Vector2d& lo, Eigen::Vector2d& hi)
{
  const Eigen::Vector2d to_edges = toPixelEdges(K);
  lo = Eigen::Vector2d::Constant(HUGE_VAL), hi = -lo;
  for (const Eigen::Vector3f& p : model.points) {
    const Eigen::Vector3d c = R * p.cast<double>() + t;
    if (!(c.z() > 0))
      return false;
    const Eigen::Vector2d e = K.project(c) + to_edges;
    lo = lo.cwiseMin(e), hi = hi.cwiseMax(e);
  }
  return !model.points.empty();
}

/** The intersection over union of the bounding box of every sample of `model` projected
 *  at `pose` and the core of `box` (boxCore()), both inside the w x h image. 0 when a
 *  sample is at or behind the camera. */
double boxFit(const SurfaceSamples& model, const Pose& pose, const Intrinsics& K, const Box& box, double margin, int w,
              int h)
{
  Eigen::Vector2d lo, hi;
  if (box.empty() || !projectedBounds(model, pose.linear(), pose.translation(), K, lo, hi))
    return 0;
  const Eigen::Vector2d image(w, h);
  lo = lo.cwiseMax(0.0), hi = hi.cwiseMin(image);
  const BoxCore c = boxCore(box, margin, w, h);
  const Eigen::Vector2d overlap = (hi.cwiseMin(c.hi) - lo.cwiseMax(c.lo)).cwiseMax(0.0);
  const double inter = overlap.prod();
  const double uni = (hi - lo).cwiseMax(0.0).prod() + (c.hi - c.lo).prod() - inter;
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

std::optional<Pose> boxFittedPose(const SurfaceSamples& model, const Eigen::Matrix3d& rotation, const Intrinsics& K,
                                  const Box& box_in, double margin, int width, int height)
{
  const Box box = box_in.clipped(width, height);
  if (model.points.empty() || box.empty() || !(margin >= 0) || !rotation.allFinite())
    return std::nullopt;
  const BoxCore c = boxCore(box, margin, width, height);
  const Eigen::Vector2d f(K.fx, K.fy), size = c.hi - c.lo;
  auto sized = [&](int a) { return c.free_lo[a] && c.free_hi[a] && size[a] > 0; }; // tells the distance
  double sized_extent = 0;
  for (int a = 0; a < 2; ++a)
    if (sized(a))
      sized_extent = std::max(sized_extent, size[a]);
  if (!(sized_extent > 0))
    return std::nullopt;
  // Start on the ray through the core's middle, at the distance where twice the samples'
  // farthest reach from the model's origin spans the core (and not nearer than that
  // reach); then alternate: the distance from the projected size, the sideways shift from
  // the free sides.
  double reach = 0;
  for (const Eigen::Vector3f& p : model.points)
    reach = std::max(reach, double(p.norm()));
  const Eigen::Vector2d mid = 0.5 * (c.lo + c.hi) - toPixelEdges(K);
  double z = std::max(2 * reach * f.maxCoeff() / sized_extent, 1.5 * reach);
  Eigen::Vector3d t(z * (mid.x() - K.cx) / K.fx, z * (mid.y() - K.cy) / K.fy, z);
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::Vector2d lo, hi;
    if (!projectedBounds(model, rotation, t, K, lo, hi))
      return std::nullopt;
    double ratio = 0;
    int axes = 0;
    for (int a = 0; a < 2; ++a)
      if (sized(a))
        ratio += (hi[a] - lo[a]) / size[a], ++axes;
    ratio /= axes;
    if (!(ratio > 0) || !std::isfinite(ratio))
      return std::nullopt; // the samples project to a point: no size to compare
    // Farther by the ratio: the projection shrinks about the origin's image, o.
    const Eigen::Vector2d o = K.project(t) + toPixelEdges(K);
    lo = o + (lo - o) / ratio, hi = o + (hi - o) / ratio;
    t *= ratio;
    Eigen::Vector2d shift = Eigen::Vector2d::Zero();
    for (int a = 0; a < 2; ++a) {
      if (c.free_lo[a] && c.free_hi[a])
        shift[a] = 0.5 * ((c.lo[a] + c.hi[a]) - (lo[a] + hi[a]));
      else if (c.free_lo[a])
        shift[a] = c.lo[a] - lo[a];
      else if (c.free_hi[a])
        shift[a] = c.hi[a] - hi[a];
    }
    t.x() += shift.x() * t.z() / K.fx;
    t.y() += shift.y() * t.z() / K.fy;
    if (std::abs(ratio - 1) < 1e-5 && shift.norm() < 1e-3)
      break;
  }
  if (!t.allFinite() || !(t.z() > 0))
    return std::nullopt;
  Pose pose = Pose::Identity();
  pose.linear() = rotation;
  pose.translation() = t;
  return pose;
}

} // namespace hocp
