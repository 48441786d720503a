// Baseline "fpfh-sac+icp": FPFH features, pcl::SampleConsensusPrerejective, then PCL ICP.
// The defaults are those of PCL's alignment tutorial (alignment_prerejective): inlier
// distance 2.5 leaf sizes, correspondence randomness 5. Options (doc/eval.md):
//   maxcorr     inlier distance in leaf sizes (2.5; earlier reports 1)
//   randomness  nearest features a correspondence is drawn from (5; earlier reports 3)
#include "baselines.h"

#include <pcl/features/fpfh.h>
#include <pcl/registration/sample_consensus_prerejective.h>
#include <pcl/search/kdtree.h>

#include <cmath>
#include <cstdlib>
#include <map>

namespace hocp::eval::detail {

namespace {

using Features = pcl::PointCloud<pcl::FPFHSignature33>;

constexpr double kLeaf = 0.03;          // of the diameter
constexpr double kNormalRadius = 0.06;  // of the diameter
constexpr double kFeatureRadius = 0.25; // of the diameter

Features::Ptr computeFpfh(const CloudPN::Ptr& cloud, double radius)
{
  auto f = std::make_shared<Features>();
  pcl::FPFHEstimation<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> est;
  est.setInputCloud(cloud);
  est.setInputNormals(cloud);
  est.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointNormal>>());
  est.setRadiusSearch(radius);
  est.compute(*f);
  return f;
}

struct FpfhModel {
  CloudPN::Ptr cloud;
  Features::Ptr features;
};

struct FpfhSettings {
  double max_correspondence_leaves = 2.5;
  int randomness = 5;
};

class FpfhSacMethod : public RegistrationMethod {
public:
  explicit FpfhSacMethod(const FpfhSettings& s) : settings_(s) {}
  std::string name() const override { return "fpfh-sac+icp"; }
  // Not concurrent: the sampler draws from std::rand(), whose one global sequence is
  // seeded per call so that runs repeat.
  // Global: the model is matched against the whole crop, which may be the whole image.
  bool findsWithoutBox() const override { return true; }

protected:
  void train(const ObjectModel& model) override
  {
    FpfhModel m;
    m.cloud = downsample(*model.cloud, kLeaf * model.diameter);
    if (m.cloud->size() < 10)
      throw Error("fpfh-sac: model " + std::to_string(model.obj_id) + " has too few points after downsampling");
    m.features = computeFpfh(m.cloud, kFeatureRadius * model.diameter);
    const auto lock = preparationLock();
    models_[model.obj_id] = m;
  }

  MethodResult run(const MethodInput& in) override
  {
    MethodResult r;
    const ObjectModel& model = *in.model;
    const FpfhModel& m = models_.at(model.obj_id);
    const double d = model.diameter;
    auto scene = sceneWithNormals(*in.crop, kLeaf * d, kNormalRadius * d);
    if (scene->size() < 10) {
      r.error = "fpfh-sac: scene has too few points with normals";
      return r;
    }
    auto scene_f = computeFpfh(scene, kFeatureRadius * d);
    // Inlier fraction 0.25 of the model first; occluded objects often have no sample that
    // explains that much, then once more at 0.12 (lower from the start lets small, flat
    // consensus sets such as the table win: measured on the demo object).
    Eigen::Matrix4f T = Eigen::Matrix4f::Identity();
    for (float inlier_fraction : {0.25f, 0.12f}) {
      pcl::SampleConsensusPrerejective<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> sac;
      sac.setInputSource(m.cloud);
      sac.setSourceFeatures(m.features);
      sac.setInputTarget(scene);
      sac.setTargetFeatures(scene_f);
      sac.setMaximumIterations(50000);
      sac.setNumberOfSamples(3);
      sac.setCorrespondenceRandomness(settings_.randomness);
      sac.setSimilarityThreshold(0.9f);
      sac.setMaxCorrespondenceDistance(float(settings_.max_correspondence_leaves * kLeaf * d));
      sac.setInlierFraction(inlier_fraction);
      std::srand(12345); // the sampler uses rand(): deterministic per call
      CloudPN aligned;
      sac.align(aligned);
      // Without a sample that explains inlier_fraction of the model, PCL leaves the
      // identity (hasConverged() false).
      T = sac.getFinalTransformation();
      if (sac.hasConverged() && T.allFinite() && !T.isIdentity())
        break;
    }
    if (!T.allFinite() || T.isIdentity()) {
      r.error = "fpfh-sac: no sample with 0.12 of the model as inliers";
      return r;
    }
    Pose pose(T.cast<double>());
    pose.linear() = Eigen::Quaterniond(pose.rotation()).normalized().toRotationMatrix();
    const RefineResult ref = refineIcp(model, *in.crop, pose, 0.2);
    if (ref.converged)
      pose = ref.pose;
    r.ok = true;
    r.pose = pose;
    r.score = supportScore(model, *in.crop, pose);
    return r;
  }

private:
  FpfhSettings settings_;
  std::map<int, FpfhModel> models_;
};

} // namespace

std::unique_ptr<RegistrationMethod> makeFpfhSacMethod(MethodOptions& o)
{
  FpfhSettings s;
  s.max_correspondence_leaves = o.number("maxcorr", s.max_correspondence_leaves);
  const double k = o.number("randomness", s.randomness);
  if (!(s.max_correspondence_leaves > 0 && s.max_correspondence_leaves <= 20))
    throw Error("fpfh-sac+icp: maxcorr must be in (0, 20] leaf sizes");
  if (!(k >= 1 && k <= 100 && k == std::floor(k)))
    throw Error("fpfh-sac+icp: randomness must be a whole number in [1, 100]");
  s.randomness = int(k);
  return std::make_unique<FpfhSacMethod>(s);
}

} // namespace hocp::eval::detail
