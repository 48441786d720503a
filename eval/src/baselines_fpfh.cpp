// Baseline "fpfh-sac+icp": FPFH features, pcl::SampleConsensusPrerejective, then PCL ICP.
#include "baselines.h"

#include <pcl/features/fpfh.h>
#include <pcl/registration/sample_consensus_prerejective.h>
#include <pcl/search/kdtree.h>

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

class FpfhSacMethod : public RegistrationMethod {
public:
  std::string name() const override { return "fpfh-sac+icp"; }

protected:
  void train(const ObjectModel& model) override
  {
    FpfhModel m;
    m.cloud = downsample(*model.cloud, kLeaf * model.diameter);
    if (m.cloud->size() < 10)
      throw Error("fpfh-sac: model " + std::to_string(model.obj_id) +
                  " has too few points after downsampling");
    m.features = computeFpfh(m.cloud, kFeatureRadius * model.diameter);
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
      pcl::SampleConsensusPrerejective<pcl::PointNormal, pcl::PointNormal,
                                       pcl::FPFHSignature33>
          sac;
      sac.setInputSource(m.cloud);
      sac.setSourceFeatures(m.features);
      sac.setInputTarget(scene);
      sac.setTargetFeatures(scene_f);
      sac.setMaximumIterations(50000);
      sac.setNumberOfSamples(3);
      sac.setCorrespondenceRandomness(3);
      sac.setSimilarityThreshold(0.9f);
      sac.setMaxCorrespondenceDistance(float(kLeaf * d));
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
  std::map<int, FpfhModel> models_;
};

} // namespace

std::unique_ptr<RegistrationMethod> makeFpfhSacMethod()
{
  return std::make_unique<FpfhSacMethod>();
}

} // namespace hocp::eval::detail
