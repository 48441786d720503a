#include "visible_samples.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hocp::detail {

Eigen::Vector3d sampleCentre(const SurfaceSamples& model)
{
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : model.points)
    centre += p.cast<double>();
  return centre / double(std::max<std::size_t>(1, model.points.size()));
}

void visibleSamples(const SurfaceSamples& model, const Pose& pose, const Intrinsics& K, double diameter,
                    std::vector<VisibleSample>& out, std::vector<float>& grid)
{
  constexpr int kCell = 4; // pixels per z-buffer cell: about one sample per cell on LM-O
  out.clear();
  const Eigen::Matrix3d R = pose.linear();
  const Eigen::Vector3d t = pose.translation();
  const std::size_t n = std::min(model.points.size(), model.normals.size());
  int cx0 = std::numeric_limits<int>::max(), cy0 = cx0, cx1 = -1, cy1 = -1;
  for (std::size_t i = 0; i < n; ++i) {
    VisibleSample s;
    s.point = R * model.points[i].cast<double>() + t;
    s.normal = R * model.normals[i].cast<double>();
    if (!(s.point.z() > 0) || s.normal.dot(s.point) >= 0) // behind the camera, or facing away
      continue;
    const Eigen::Vector2d uv = K.project(s.point);
    const double fx = std::floor(uv.x() - K.pixel_center + 0.5), fy = std::floor(uv.y() - K.pixel_center + 0.5);
    if (!(fx >= 0 && fy >= 0 && fx < K.width && fy < K.height))
      continue;
    s.x = int(fx);
    s.y = int(fy);
    cx0 = std::min(cx0, s.x / kCell);
    cy0 = std::min(cy0, s.y / kCell);
    cx1 = std::max(cx1, s.x / kCell);
    cy1 = std::max(cy1, s.y / kCell);
    out.push_back(s);
  }
  if (out.empty())
    return;
  const int gw = cx1 - cx0 + 1, gh = cy1 - cy0 + 1;
  grid.assign(std::size_t(gw) * std::size_t(gh), std::numeric_limits<float>::infinity());
  auto cell = [&](const VisibleSample& s) -> float& {
    return grid[std::size_t(s.y / kCell - cy0) * std::size_t(gw) + std::size_t(s.x / kCell - cx0)];
  };
  for (const auto& s : out)
    cell(s) = std::min(cell(s), float(s.point.z()));
  const double margin = 0.1 * diameter;
  out.erase(
      std::remove_if(out.begin(), out.end(), [&](const VisibleSample& s) { return s.point.z() > cell(s) + margin; }),
      out.end());
}

} // namespace hocp::detail
