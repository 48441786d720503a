#include <hocp/eval/refine.h>
#include <hocp/core/stopwatch.h>

#include "baselines.h"

#include <cmath>

namespace hocp::eval {

IcpRefinement refineWithIcp(const ObjectModel& model, const pcl::PointCloud<pcl::PointXYZ>& crop, const Pose& initial)
{
  const detail::RefineResult r = detail::refineIcp(model, crop, initial);
  IcpRefinement out;
  out.pose = r.pose;
  out.converged = r.converged;
  out.score = detail::supportScore(model, crop, r.pose);
  return out;
}

SurfaceSamples surfaceSamples(const ObjectModel& model)
{
  SurfaceSamples s;
  if (!model.cloud)
    return s;
  s.points.reserve(model.cloud->size());
  s.normals.reserve(model.cloud->size());
  for (const auto& p : *model.cloud) {
    const Eigen::Vector3f n(p.normal_x, p.normal_y, p.normal_z);
    if (!p.getVector3fMap().allFinite() || !n.allFinite() || !(n.norm() > 0.5f))
      continue; // scans may have points without a normal
    s.points.push_back(p.getVector3fMap());
    s.normals.push_back(n.normalized());
  }
  return s;
}

PoolOptions poolOptionsFrom(MethodOptions& o)
{
  PoolOptions p;
  const double pool = o.number("pool", p.max_candidates);
  const double turns = o.number("turns", p.add_turns ? 1 : 0);
  p.score.tolerance = o.number("score_tol", p.score.tolerance);
  p.score.seen_weight = o.number("seen_weight", p.score.seen_weight);
  p.score.box_margin = o.number("box_margin", kBoxMarginOfInput);
  p.score.box_weight = o.number("box_weight", p.score.box_weight);
  p.tilt_below = o.number("tilt_below", p.tilt_below);
  const double tilt_members = o.number("tilt_members", p.tilt_members);
  p.tilt_deg = o.number("tilt_deg", p.tilt_deg);
  p.box_below = o.number("box_below", p.box_below);
  const double box_members = o.number("box_members", p.box_members);
  if (!(pool >= 1 && pool <= 1000 && pool == std::floor(pool)))
    throw Error("refine: pool must be a whole number in [1, 1000], got " + std::to_string(pool));
  if (turns != 0 && turns != 1)
    throw Error("refine: turns must be 0 or 1, got " + std::to_string(turns));
  if (!(p.score.tolerance > 0 && p.score.tolerance <= 1))
    throw Error("refine: score_tol must be in (0, 1] diameters, got " + std::to_string(p.score.tolerance));
  if (!(p.score.seen_weight >= 0 && p.score.seen_weight <= 4))
    throw Error("refine: seen_weight must be in [0, 4], got " + std::to_string(p.score.seen_weight));
  if (const std::string problem = std::isnan(p.score.box_margin) ? "" : boxMarginProblem(p.score.box_margin);
      !problem.empty())
    throw Error("refine: box_margin: " + problem);
  if (!(p.score.box_weight >= 0 && p.score.box_weight <= 4))
    throw Error("refine: box_weight must be in [0, 4], got " + std::to_string(p.score.box_weight));
  if (!(p.tilt_below >= 0 && p.tilt_below <= 1))
    throw Error("refine: tilt_below must be in [0, 1] (0: off), got " + std::to_string(p.tilt_below));
  if (!(tilt_members >= 0 && tilt_members <= 100 && tilt_members == std::floor(tilt_members)))
    throw Error("refine: tilt_members must be a whole number in [0, 100], got " + std::to_string(tilt_members));
  if (!(p.tilt_deg > 0 && p.tilt_deg <= 180))
    throw Error("refine: tilt_deg must be in (0, 180] degrees, got " + std::to_string(p.tilt_deg));
  if (!(p.box_below >= 0 && p.box_below <= 1))
    throw Error("refine: box_below must be in [0, 1] (0: off), got " + std::to_string(p.box_below));
  if (!(box_members >= 0 && box_members <= 100 && box_members == std::floor(box_members)))
    throw Error("refine: box_members must be a whole number in [0, 100], got " + std::to_string(box_members));
  p.tilt_members = int(tilt_members);
  p.box_members = int(box_members);
  p.max_candidates = int(pool);
  p.add_turns = turns == 1;
  return p;
}

PoolOptions poolOptionsFor(const PoolOptions& options, const MethodInput& input)
{
  PoolOptions p = options;
  if (std::isnan(p.score.box_margin))
    p.score.box_margin = input.box_margin;
  return p;
}

MethodResult refineCandidates(const MethodInput& in, const SurfaceSamples& samples, const std::vector<Pose>& candidates,
                              const PoolOptions& options)
{
  const auto t_pool = StageClock::now();
  MethodResult r;
  auto timed = [&]() -> MethodResult& { // every way out says how long it took
    r.stages.push_back({"pool refine + score", secondsSince(t_pool)});
    return r;
  };
  if (!in.depth || !in.model) {
    r.error = "refine: needs the depth image and the model";
    return timed();
  }
  if (candidates.empty()) {
    r.error = "refine: no candidate pose";
    return timed();
  }
  const PoolOptions pool_options = poolOptionsFor(options, in);
  std::vector<PoolMember> members =
      refinePool(samples, in.model->diameter, *in.depth, in.K, in.box, candidates, pool_options);
  addBoxFittedMembers(samples, in.model->diameter, *in.depth, in.K, in.box, pool_options, members);
  addTiltedMembers(samples, in.model->diameter, *in.depth, in.K, in.box, pool_options, members);
  takePool(members, r);
  return timed();
}

void takePool(const std::vector<PoolMember>& pool, MethodResult& r)
{
  if (pool.empty()) {
    r.ok = false;
    r.error = "refine: no finite candidate pose";
    return;
  }
  for (const auto& m : pool)
    r.hypotheses.push_back({m.pose, m.score.score});
  r.ok = true;
  r.pose = pool.front().pose;
  r.score = pool.front().score.score;
}

} // namespace hocp::eval
