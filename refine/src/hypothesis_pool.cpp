#include <hocp/refine/hypothesis_pool.h>

#include "visible_samples.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace hocp {

namespace {

/** m's refinement from m.start, its score, and its pose. */
void refineMember(const SurfaceSamples& model, double diameter, const DepthImage& depth, const Intrinsics& K,
                  const Box& box, const PoolOptions& o, PoolMember& m)
{
  m.icp = refineProjective(model, diameter, depth, K, box, m.start, o.icp);
  m.score = scoreOcclusionAware(model, diameter, depth, K, box, m.icp.pose, o.score);
  m.pose = m.icp.pose;
}

void sortBestFirst(std::vector<PoolMember>& pool)
{
  std::stable_sort(pool.begin(), pool.end(),
                   [](const PoolMember& a, const PoolMember& b) { return a.score.score > b.score.score; });
}

/** `added` joins `members`, best first again (ties: the members before); its size. */
std::size_t joinBestFirst(std::vector<PoolMember>& members, const std::vector<PoolMember>& added)
{
  members.insert(members.end(), added.begin(), added.end());
  sortBestFirst(members);
  return added.size();
}

double rotationAngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b)
{
  const Eigen::Matrix3d d = a.transpose() * b;
  return std::acos(std::clamp((d.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
}

double rotationAngleDeg(const Pose& a, const Pose& b) { return rotationAngleDeg(a.linear(), b.linear()); }

/** `pose` moved along its line of sight by the depth difference that most of its visible
 *  samples in `box` share with the scene, among those within half a diameter (bins of the
 *  score's tolerance, each with its neighbours): the box gives the distance to a few per
 *  cent, the object's visible surface exactly, and an occluder further in front or the
 *  table behind stays out (an occluder less than half a diameter in front that covers more
 *  of the samples than the object does wins). The pose as it was when fewer than 10
 *  samples agree: too few to say where the surface is. */
Pose slidToTheScene(const SurfaceSamples& model, double diameter, const DepthImage& depth, const Intrinsics& K,
                    const Box& box_in, const Pose& pose, double tolerance)
{
  std::vector<detail::VisibleSample> visible;
  std::vector<float> grid;
  detail::visibleSamples(model, pose, K, diameter, visible, grid);
  const Box b = box_in.clipped(depth.width, depth.height);
  const double reach = 0.5 * diameter, bin = std::max(tolerance, 0.01) * diameter;
  if (!(bin > 0) || !std::isfinite(bin) || !(pose.translation().z() > 0))
    return pose;
  const int bins = 2 * int(std::ceil(reach / bin)) + 1;
  std::vector<int> count(bins, 0);
  std::vector<double> sum(bins, 0.0);
  for (const auto& v : visible) {
    if (v.x < b.x || v.y < b.y || v.x >= b.x + b.width || v.y >= b.y + b.height)
      continue;
    const float z = depth(v.x, v.y);
    const double dz = double(z) - v.point.z();
    if (!(z > 0) || !std::isfinite(z) || std::abs(dz) > reach)
      continue;
    const int k = std::clamp(int(std::floor(dz / bin)) + bins / 2, 0, bins - 1);
    ++count[k], sum[k] += dz;
  }
  int best = -1, best_count = 0;
  for (int k = 0; k < bins; ++k) {
    const int c = count[k] + (k > 0 ? count[k - 1] : 0) + (k + 1 < bins ? count[k + 1] : 0);
    if (c > best_count)
      best = k, best_count = c;
  }
  if (best_count < 10)
    return pose;
  double dz = 0;
  for (int k = std::max(0, best - 1); k <= std::min(bins - 1, best + 1); ++k)
    dz += sum[k];
  dz /= best_count;
  Pose slid = pose; // along the ray through the model's origin, dz deeper
  slid.translation() *= 1 + dz / pose.translation().z();
  return slid;
}

} // namespace

std::vector<PoolMember> refinePool(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                   const Intrinsics& K, const Box& box, const std::vector<Pose>& candidates,
                                   const PoolOptions& o, const std::vector<PoolMember>* refined_before)
{
  // The starts: the candidates, then the best one's 180-degree turns about the model's
  // axes through its centre (the failures of LM-O: a driller seen from the back).
  std::vector<std::pair<Pose, int>> starts;
  for (std::size_t i = 0; i < candidates.size(); ++i)
    if (candidates[i].matrix().allFinite())
      starts.emplace_back(candidates[i], int(i));
  // The turns go right after the best candidate, so that the cap keeps them.
  const std::size_t turns = o.add_turns && !starts.empty() ? 3 : 0;
  if (turns > 0) {
    const Eigen::Vector3d centre = detail::sampleCentre(model);
    for (int axis = 0; axis < 3; ++axis) {
      Pose turn = Pose::Identity();
      turn.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
      turn.translation() = centre - turn.linear() * centre; // about the centre
      starts.insert(starts.begin() + std::ptrdiff_t(std::min<std::size_t>(starts.size(), 1 + std::size_t(axis))),
                    {starts.front().first * turn, starts.front().second});
    }
  }
  // Near-duplicates: the first given is kept.
  std::vector<std::pair<Pose, int>> kept;
  std::vector<bool> kept_turned;
  for (std::size_t i = 0; i < starts.size(); ++i) {
    bool duplicate = false;
    for (const auto& k : kept)
      duplicate |= (k.first.translation() - starts[i].first.translation()).norm() < o.merge_translation * diameter &&
                   rotationAngleDeg(k.first, starts[i].first) < o.merge_rotation_deg;
    if (!duplicate && int(kept.size()) < o.max_candidates) {
      kept.push_back(starts[i]);
      kept_turned.push_back(i >= 1 && i <= turns);
    }
  }
  std::vector<PoolMember> pool;
  pool.reserve(kept.size());
  for (std::size_t i = 0; i < kept.size(); ++i) {
    PoolMember m;
    m.start = kept[i].first;
    m.source = kept[i].second;
    m.turned = kept_turned[i];
    const PoolMember* known = nullptr;
    if (refined_before)
      for (const PoolMember& b : *refined_before)
        if (!known && b.start.matrix() == m.start.matrix())
          known = &b;
    if (known) {
      m.icp = known->icp;
      m.score = known->score;
      m.pose = m.icp.pose;
    }
    else
      refineMember(model, diameter, depth, K, box, o, m);
    pool.push_back(m);
  }
  sortBestFirst(pool);
  return pool;
}

std::size_t addTiltedMembers(const SurfaceSamples& model, double diameter, const DepthImage& depth, const Intrinsics& K,
                             const Box& box, const PoolOptions& o, std::vector<PoolMember>& members)
{
  if (!(o.tilt_below > 0) || members.empty() || !(members.front().score.score < o.tilt_below))
    return 0;
  std::vector<PoolMember> tilted;
  const std::size_t n = std::min(members.size(), std::size_t(std::max(0, o.tilt_members)));
  for (std::size_t i = 0; i < n; ++i)
    for (int axis = 0; axis < 2; ++axis)
      for (const double sign : {-1.0, 1.0}) {
        const Pose& p = members[i].pose;
        PoolMember m;
        m.start = p;
        m.start.linear() =
            Eigen::AngleAxisd(sign * o.tilt_deg * M_PI / 180.0, Eigen::Vector3d::Unit(axis)) * p.linear();
        m.source = members[i].source;
        m.tilted = true;
        refineMember(model, diameter, depth, K, box, o, m);
        tilted.push_back(m);
      }
  return joinBestFirst(members, tilted);
}

std::size_t addBoxFittedMembers(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                const Intrinsics& K, const Box& box, const PoolOptions& o,
                                std::vector<PoolMember>& members)
{
  if (!(o.box_below > 0) || !(o.score.box_margin >= 0) || !(diameter > 0) || !std::isfinite(diameter) ||
      members.empty() || !(members.front().score.score < o.box_below))
    return 0;
  // The rotations: the best members', and their 180-degree turns about the model's axes
  // (behind an occluder the best members are often such a turn of the right pose).
  std::vector<std::pair<Eigen::Matrix3d, int>> rotations; // with the member it came from
  const std::size_t n = std::min(members.size(), std::size_t(std::max(0, o.box_members)));
  for (std::size_t i = 0; i < n; ++i)
    for (int turn = -1; turn < 3; ++turn) { // (-1: as it is)
      Eigen::Matrix3d R = members[i].pose.linear();
      if (turn >= 0)
        R = R * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::Unit(turn)).toRotationMatrix();
      bool duplicate = false;
      for (const auto& r : rotations)
        duplicate |= rotationAngleDeg(r.first, R) < o.merge_rotation_deg;
      if (!duplicate)
        rotations.emplace_back(R, members[i].source);
    }
  std::vector<PoolMember> fitted;
  for (const auto& [R, source] : rotations) {
    const std::optional<Pose> start = boxFittedPose(model, R, K, box, o.score.box_margin, depth.width, depth.height);
    if (!start)
      continue;
    PoolMember m;
    m.start = slidToTheScene(model, diameter, depth, K, box, *start, o.score.tolerance);
    if (!m.start.matrix().allFinite())
      continue;
    m.source = source;
    m.box_fitted = true;
    refineMember(model, diameter, depth, K, box, o, m);
    fitted.push_back(m);
  }
  return joinBestFirst(members, fitted);
}

} // namespace hocp
