#include <hocp/eval/ihf_methods.h>

#include <hocp/eval/refine.h>
#include <hocp/core/stopwatch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

namespace hocp::eval {

std::string ForestSource::pathFor(int obj_id) const
{
  char name[32];
  std::snprintf(name, sizeof name, "obj_%06d.ihf", obj_id);
  return dir_.empty() ? std::string(name) : dir_ + "/" + name;
}

std::shared_ptr<const IhfModel> ForestSource::get(int obj_id)
{
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = loaded_.find(obj_id);
  if (it != loaded_.end())
    return it->second;
  const std::string path = pathFor(obj_id);
  if (dir_.empty() || !std::filesystem::exists(path))
    throw Error("no forest for object " + std::to_string(obj_id) + ": expected " + path +
                " (train it with hocp_train, pass the folder with --forests)");
  auto model = IhfModel::load(path);
  loaded_[obj_id] = model;
  return model;
}

namespace {

/** The forest's stages summed over its iterations, in pipeline order. "input checks" is
 *  the rest of the estimator's own time: the depth checks before the first iteration. */
std::vector<eval::StageTime> ihfStages(const IhfResult& res)
{
  double features = 0, forest = 0, modes = 0, verify = 0, removal = 0, iterations = res.seconds_seeds;
  for (const auto& it : res.iterations) {
    features += it.seconds_features;
    forest += it.seconds_forest;
    modes += it.seconds_modes - it.seconds_verify;
    verify += it.seconds_verify;
    removal += it.seconds_removal;
    iterations += it.seconds + it.seconds_removal;
  }
  std::vector<eval::StageTime> stages = {{"input checks", std::max(0.0, res.seconds - iterations)},
                                         {"hocp features", features},
                                         {"forest votes", forest},
                                         {"mean shift", modes},
                                         {"verification renders", verify},
                                         {"clutter removal", removal}};
  if (res.seconds_seeds > 0) // (only the targets whose seeds were voted)
    stages.push_back({"depth seeds", res.seconds_seeds});
  return stages;
}

/** What follows the forest: nothing (ihf), PCL ICP on the kept pixels (ihf+icp), or the
 *  pool refinement on the depth image (ihf+refine). */
enum class IhfRefinement { None, Icp, Pool };

class IhfMethod : public eval::RegistrationMethod {
public:
  IhfMethod(std::string name, IhfOptions options, IhfRefinement refinement, PoolOptions pool,
            std::shared_ptr<ForestSource> forests)
      : name_(std::move(name)), options_(options), refinement_(refinement), pool_(pool), forests_(std::move(forests))
  {
  }
  std::string name() const override { return name_; }
  // estimate() is const and thread-safe (ihf.h); the estimators are only read.
  bool concurrentEstimates() const override { return true; }

protected:
  void train(const eval::ObjectModel& model) override
  {
    auto forest = forests_->get(model.obj_id);
    auto estimator = std::make_unique<IhfEstimator>(forest, options_);
    auto samples = std::make_unique<SurfaceSamples>(eval::surfaceSamples(model));
    const auto lock = preparationLock();
    estimators_[model.obj_id] = std::move(estimator);
    samples_[model.obj_id] = std::move(samples);
  }

  eval::MethodResult run(const eval::MethodInput& in) override
  {
    eval::MethodResult r;
    if (!in.depth)
      throw Error(name_ + " needs the organized depth image");
    const IhfEstimator& estimator = *estimators_.at(in.model->obj_id);
    IhfResult res = estimator.estimate(*in.depth, in.K, in.box);
    if (refinement_ == IhfRefinement::Pool && res.ok)
      return refinedPool(in, estimator, res);
    r.stages = ihfStages(res);
    if (!res.ok) {
      r.error = res.error;
      return r;
    }
    r.ok = true;
    r.pose = res.pose;
    r.score = res.score;
    for (const auto& h : res.top)
      r.hypotheses.push_back({h.pose, h.score});
    if (refinement_ == IhfRefinement::Icp) {
      // ICP sees the pixels the forest kept (clutter removed), not the whole box.
      // res.kept is a mask over the box, as depthToPoints' points are.
      const auto t_icp = StageClock::now();
      const std::vector<Eigen::Vector3f> box_points = depthToPoints(*in.depth, in.K, in.box);
      pcl::PointCloud<pcl::PointXYZ> kept;
      for (std::size_t i = 0; i < box_points.size() && i < res.kept.data.size(); ++i)
        if (res.kept.data[i] && std::isfinite(box_points[i].z()))
          kept.push_back(pcl::PointXYZ(box_points[i].x(), box_points[i].y(), box_points[i].z()));
      // (Too few kept points for ICP: fall back to the box.)
      const bool use_kept = kept.size() >= 30;
      const eval::IcpRefinement ref = eval::refineWithIcp(*in.model, use_kept ? kept : *in.crop, res.pose);
      r.stages.push_back({"icp", secondsSince(t_icp)});
      r.pose = ref.pose;
      // Rank by the forest's confidence times the support the refined pose finds.
      r.score = res.score * (0.5 + ref.score);
      r.hypotheses.clear();
      r.hypotheses.push_back({r.pose, r.score});
    }
    return r;
  }

private:
  // The pool (IhfResult::pool: the output iteration's hypotheses, best first, the depth
  // seeds' when the estimator's refine() votes them, every other iteration's and the
  // further rotation modes) refined and scored; refine() runs the held-back iterations too.
  eval::MethodResult refinedPool(const eval::MethodInput& in, const IhfEstimator& estimator, IhfResult& res) const
  {
    const auto t_pool = StageClock::now();
    const double forest_before = res.seconds; // (refine() adds its iterations' and seeds' time)
    const std::vector<PoolMember> members = estimator.refine(*in.depth, in.K, in.box, *samples_.at(in.model->obj_id),
                                                             in.model->diameter, eval::poolOptionsFor(pool_, in), res);
    const double seconds = secondsSince(t_pool) - (res.seconds - forest_before); // those have their own stages
    eval::MethodResult r;
    r.stages = ihfStages(res);
    r.stages.push_back({"pool refine + score", seconds});
    eval::takePool(members, r);
    return r;
  }

  std::string name_;
  IhfOptions options_;
  IhfRefinement refinement_;
  PoolOptions pool_;
  std::shared_ptr<ForestSource> forests_;
  std::map<int, std::unique_ptr<IhfEstimator>> estimators_;
  std::map<int, std::unique_ptr<SurfaceSamples>> samples_;
};

} // namespace

void registerIhfMethods(std::shared_ptr<ForestSource> forests, const std::string& ihf_options)
{
  IhfOptions base,
      pool_base = refiningIhfOptions(); // (ihf+refine's pool is refined: it judges the iterations and seeds)
  setIhfOptions(base, ihf_options);
  setIhfOptions(pool_base, ihf_options);
  base.iterate_below = 0; // (only a refined pool can judge the held-back iterations)
  // Settings after the name change the run's options for that method alone
  // ("ihf:verify=0:output_best=0"), and forests=DIR takes its forests from another folder,
  // so that configurations run side by side in one interleaved benchmark.
  // One source per folder, so that methods of one folder load each forest once.
  struct Sources {
    std::mutex mutex;
    std::map<std::string, std::shared_ptr<ForestSource>> by_dir;
  };
  auto sources = std::make_shared<Sources>();
  auto factory = [forests, base, pool_base, sources](const std::string& name, bool k0, IhfRefinement refinement) {
    return eval::MethodFactory([=](eval::MethodOptions& o) -> std::unique_ptr<eval::RegistrationMethod> {
      const std::string dir = o.text("forests", "");
      const PoolOptions pool = refinement == IhfRefinement::Pool ? eval::poolOptionsFrom(o) : PoolOptions{};
      IhfOptions options = refinement == IhfRefinement::Pool ? pool_base : base;
      for (const auto& [key, value] : o.takeUnread())
        setIhfOption(options, key, value); // names the key it does not know
      if (refinement != IhfRefinement::Pool)
        refuseHeldBackIterations(options, name);
      if (k0)
        options.iterations = 0; // ihf-k0 is the initial registration whatever is asked
      options.validate();       // a value out of range fails here, not on every target
      std::shared_ptr<ForestSource> source = forests;
      if (!dir.empty()) {
        std::lock_guard<std::mutex> lock(sources->mutex);
        auto& s = sources->by_dir[dir];
        if (!s)
          s = std::make_shared<ForestSource>(dir);
        source = s;
      }
      return std::make_unique<IhfMethod>(name, options, refinement, pool, source);
    });
  };
  // ihf and ihf+icp keep the base's k (5 unless --ihf-options says otherwise).
  eval::registerMethod("ihf-k0", factory("ihf-k0", true, IhfRefinement::None));
  eval::registerMethod("ihf", factory("ihf", false, IhfRefinement::None));
  eval::registerMethod("ihf+icp", factory("ihf+icp", false, IhfRefinement::Icp));
  eval::registerMethod("ihf+refine", factory("ihf+refine", false, IhfRefinement::Pool));
}

} // namespace hocp::eval
