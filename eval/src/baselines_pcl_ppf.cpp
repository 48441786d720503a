// Baselines "pcl-ppf" and "pcl-ppf+icp": pcl::PPFRegistration as PCL 1.13 ships it.
// Its quirks, handled here: (1) the alpha accumulator has floor(2 pi / step) bins but
// indices up to round-up: with the default 12 degree step (float(2 pi / 30) rounds up) it
// writes one past the end. We use step = 2 pi / 29 (0.216661558 rad): 29 bins, largest
// index 28 (architecture.md; checked under ASan, see doc/eval.md). (2) The guess passed to
// align() is ignored. (3) With no voted pose it calls front() on an empty list: we never
// call align() with fewer than kMinScenePoints scene points, and NaN normals, which would
// produce NaN bin indices, are removed beforehand. (4) The hash map has a weak hash and
// training cost grows fast with the model size (minutes per LM-O object at Drost's 0.05 of
// the diameter). The default samples model and scene with the same step, as Drost et al.
// do; the cheaper setting of earlier reports caps the model at 400 points (cap=400).
//
// Options (method name "pcl-ppf:key=value:..."; doc/eval.md):
//   leaf  model and scene sampling step, and the hash map's distance step, in diameters (0.05)
//   cap   at most this many model points, the step made coarser until it fits (0: no cap)
//   rot   rotation clustering threshold, degrees (default: chosen on the tune frames)
//   refs  every refs-th scene point is a reference point (5)
#include "baselines.h"

#include <hocp/eval/refine.h>
#include <hocp/core/stopwatch.h>

#include <pcl/console/print.h>
#include <pcl/features/ppf.h>
#include <pcl/features/impl/ppf.hpp>
#include <pcl/registration/ppf_registration.h>

#include <cmath>
#include <map>

namespace hocp::eval::detail {

namespace {

constexpr float kAngleStep = float(2.0 * M_PI / 29.0); // 0.216661558 rad, ASan-clean
constexpr std::size_t kMinScenePoints = 20;
// 12, 20 and 30 degrees measured on the tune frames (doc/results.md, "Defaults on the tune
// frames"): 12 was the best, by one target over 30 (within noise, as 20).
constexpr double kDefaultRotationDeg = 12;

struct PpfSettings {
  double leaf = 0.05;         ///< diameters
  std::size_t max_points = 0; ///< 0: no cap
  double rotation_deg = kDefaultRotationDeg;
  int reference_rate = 5;

  /** What the trained model depends on (the key of the shared preparations). */
  std::string trainingKey() const { return std::to_string(leaf) + "/" + std::to_string(max_points); }
};

struct PpfModel {
  CloudPN::Ptr cloud;
  pcl::PPFHashMapSearch::Ptr search;
};

SharedPreparations<PpfModel>& sharedModels()
{
  static SharedPreparations<PpfModel> models;
  return models;
}

std::shared_ptr<const PpfModel> trainPpf(const ObjectModel& model, const PpfSettings& s)
{
  auto m = std::make_shared<PpfModel>();
  double leaf = s.leaf * model.diameter;
  m->cloud = downsample(*model.cloud, leaf);
  while (s.max_points > 0 && m->cloud->size() > s.max_points) {
    leaf *= 1.15;
    m->cloud = downsample(*model.cloud, leaf);
  }
  if (m->cloud->size() < 10)
    throw Error("pcl-ppf: model " + std::to_string(model.obj_id) + " has too few points after downsampling");
  pcl::PointCloud<pcl::PPFSignature>::Ptr features(new pcl::PointCloud<pcl::PPFSignature>);
  pcl::PPFEstimation<pcl::PointNormal, pcl::PointNormal, pcl::PPFSignature> est;
  est.setInputCloud(m->cloud);
  est.setInputNormals(m->cloud);
  est.compute(*features);
  m->search = std::make_shared<pcl::PPFHashMapSearch>(kAngleStep, float(s.leaf * model.diameter));
  m->search->setInputFeatureCloud(features);
  return m;
}

class PclPpfMethod : public RegistrationMethod {
public:
  PclPpfMethod(PpfRefinement refinement, const PpfSettings& settings, const PoolOptions& pool)
      : refinement_(refinement), settings_(settings), pool_(pool)
  {
  }
  std::string name() const override
  {
    return refinement_ == PpfRefinement::Icp    ? "pcl-ppf+icp"
           : refinement_ == PpfRefinement::Pool ? "pcl-ppf+refine"
                                                : "pcl-ppf";
  }
  // One PPFRegistration per call; the trained hash map is only read.
  bool concurrentEstimates() const override { return true; }
  // Global: the model is matched against the whole crop, which may be the whole image.
  bool findsWithoutBox() const override { return true; }

protected:
  void train(const ObjectModel& model) override
  {
    auto trained = sharedModels().get(model, settings_.trainingKey(), [&] { return trainPpf(model, settings_); });
    auto samples = std::make_shared<const SurfaceSamples>(surfaceSamples(model));
    const auto lock = preparationLock();
    models_[model.obj_id] = std::move(trained);
    samples_[model.obj_id] = std::move(samples);
  }

  MethodResult run(const MethodInput& in) override
  {
    MethodResult r;
    const auto t_ppf = StageClock::now(); // scene normals, voting and clustering
    const ObjectModel& model = *in.model;
    const PpfModel& m = *models_.at(model.obj_id);
    const double d = model.diameter;
    auto scene = sceneWithNormals(*in.crop, settings_.leaf * d, 0.05 * d);
    if (scene->size() < kMinScenePoints) {
      r.error = "pcl-ppf: scene has " + std::to_string(scene->size()) + " points with normals (< " +
                std::to_string(kMinScenePoints) + ")";
      return r;
    }
    pcl::PPFRegistration<pcl::PointNormal, pcl::PointNormal> reg;
    reg.setSceneReferencePointSamplingRate(unsigned(settings_.reference_rate));
    reg.setPositionClusteringThreshold(float(0.1 * d));
    reg.setRotationClusteringThreshold(float(settings_.rotation_deg / 180.0 * M_PI));
    reg.setSearchMethod(m.search);
    reg.setInputSource(m.cloud);
    reg.setInputTarget(scene);
    CloudPN aligned;
    reg.align(aligned);
    if (!reg.hasConverged()) {
      r.error = "pcl-ppf: no pose";
      return r;
    }
    const Eigen::Matrix4f T = reg.getFinalTransformation();
    if (!T.allFinite()) {
      r.error = "pcl-ppf: non-finite pose";
      return r;
    }
    Pose pose(T.cast<double>());
    // Re-orthonormalise (float quaternion average).
    pose.linear() = Eigen::Quaterniond(pose.rotation()).normalized().toRotationMatrix();
    r.stages.push_back({"ppf", secondsSince(t_ppf)});
    if (refinement_ == PpfRefinement::Pool) { // PCL gives one pose: it and its turns
      MethodResult refined = refineCandidates(in, *samples_.at(model.obj_id), {pose}, pool_);
      refined.stages.insert(refined.stages.begin(), r.stages.begin(), r.stages.end()); // ppf first
      return refined;
    }
    if (refinement_ == PpfRefinement::Icp) {
      const auto t_icp = StageClock::now();
      const RefineResult ref = refineIcp(model, *in.crop, pose);
      if (ref.converged)
        pose = ref.pose;
      r.stages.push_back({"icp", secondsSince(t_icp)});
    }
    r.ok = true;
    r.pose = pose;
    r.score = supportScore(model, *in.crop, pose);
    return r;
  }

private:
  PpfRefinement refinement_;
  PpfSettings settings_;
  PoolOptions pool_;
  std::map<int, std::shared_ptr<const PpfModel>> models_;
  std::map<int, std::shared_ptr<const SurfaceSamples>> samples_;
};

} // namespace

std::unique_ptr<RegistrationMethod> makePclPpfMethod(PpfRefinement refinement, MethodOptions& o)
{
  // PPF prints INFO on every call. Set here, when the method is made, not in train(),
  // which runs in parallel threads beside PCL code that reads the level.
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
  PpfSettings s;
  s.leaf = o.number("leaf", s.leaf);
  const double cap = o.number("cap", 0);
  s.rotation_deg = o.number("rot", s.rotation_deg);
  const double refs = o.number("refs", s.reference_rate);
  if (!(s.leaf >= 0.01 && s.leaf <= 0.5))
    throw Error("pcl-ppf: leaf must be in [0.01, 0.5] diameters, got " + std::to_string(s.leaf));
  if (!(cap == 0 || (cap >= 10 && cap == std::floor(cap))))
    throw Error("pcl-ppf: cap must be 0 (none) or a whole number >= 10, got " + std::to_string(cap));
  if (!(s.rotation_deg > 0 && s.rotation_deg <= 180))
    throw Error("pcl-ppf: rot must be in (0, 180] degrees, got " + std::to_string(s.rotation_deg));
  if (!(refs >= 1 && refs <= 1000 && refs == std::floor(refs)))
    throw Error("pcl-ppf: refs must be a whole number in [1, 1000], got " + std::to_string(refs));
  s.max_points = std::size_t(cap);
  s.reference_rate = int(refs);
  const PoolOptions pool = refinement == PpfRefinement::Pool ? poolOptionsFrom(o) : PoolOptions{};
  return std::make_unique<PclPpfMethod>(refinement, s, pool);
}

} // namespace hocp::eval::detail
