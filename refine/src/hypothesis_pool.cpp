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

double rotationAngleDeg(const Pose& a, const Pose& b)
{
  const Eigen::Matrix3d d = a.linear().transpose() * b.linear();
  return std::acos(std::clamp((d.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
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
  members.insert(members.end(), tilted.begin(), tilted.end());
  sortBestFirst(members);
  return tilted.size();
}

} // namespace hocp
