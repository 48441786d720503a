#include <hocp/refine/occlusion_score.h>

#include "visible_samples.h"

#include <cmath>

namespace hocp {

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
  return s;
}

} // namespace hocp
