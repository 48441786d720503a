// Baselines "pcl-ppf" and "pcl-ppf+icp": pcl::PPFRegistration as PCL 1.13 ships it.
// Its quirks, handled here: (1) the alpha accumulator has floor(2 pi / step) bins but
// indices up to round-up: with the default 12 degree step (float(2 pi / 30) rounds up) it
// writes one past the end. We use step = 2 pi / 29 (0.216661558 rad): 29 bins, largest
// index 28 (architecture.md; checked under ASan, see doc/eval.md). (2) The guess passed to
// align() is ignored. (3) With no voted pose it calls front() on an empty list: we never
// call align() with fewer than kMinScenePoints scene points, and NaN normals, which would
// produce NaN bin indices, are removed beforehand. (4) The hash map has a weak hash and
// training cost grows fast with the model size: the model is downsampled to 0.05 of its
// diameter.
#include "baselines.h"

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
constexpr std::size_t kMaxModelPoints = 400;

struct PpfModel {
  CloudPN::Ptr cloud;
  pcl::PPFHashMapSearch::Ptr search;
};

class PclPpfMethod : public RegistrationMethod {
public:
  explicit PclPpfMethod(bool icp) : icp_(icp) {}
  std::string name() const override { return icp_ ? "pcl-ppf+icp" : "pcl-ppf"; }

protected:
  void train(const ObjectModel& model) override
  {
    pcl::console::setVerbosityLevel(pcl::console::L_ERROR); // PPF prints INFO per call
    PpfModel m;
    // 0.05 of the diameter, coarser if that leaves more than kMaxModelPoints (training
    // grows much faster than the point count: 611 points ~8 s, the LM-O ape at 0.05
    // ~170 s on this machine).
    double leaf = 0.05 * model.diameter;
    m.cloud = downsample(*model.cloud, leaf);
    while (m.cloud->size() > kMaxModelPoints) {
      leaf *= 1.15;
      m.cloud = downsample(*model.cloud, leaf);
    }
    if (m.cloud->size() < 10)
      throw Error("pcl-ppf: model " + std::to_string(model.obj_id) +
                  " has too few points after downsampling");
    pcl::PointCloud<pcl::PPFSignature>::Ptr features(new pcl::PointCloud<pcl::PPFSignature>);
    pcl::PPFEstimation<pcl::PointNormal, pcl::PointNormal, pcl::PPFSignature> est;
    est.setInputCloud(m.cloud);
    est.setInputNormals(m.cloud);
    est.compute(*features);
    m.search = std::make_shared<pcl::PPFHashMapSearch>(
        kAngleStep, float(0.05 * model.diameter));
    m.search->setInputFeatureCloud(features);
    models_[model.obj_id] = m;
  }

  MethodResult run(const MethodInput& in) override
  {
    MethodResult r;
    const ObjectModel& model = *in.model;
    const PpfModel& m = models_.at(model.obj_id);
    const double d = model.diameter;
    auto scene = sceneWithNormals(*in.crop, 0.05 * d, 0.05 * d);
    if (scene->size() < kMinScenePoints) {
      r.error = "pcl-ppf: scene has " + std::to_string(scene->size()) +
                " points with normals (< " + std::to_string(kMinScenePoints) + ")";
      return r;
    }
    pcl::PPFRegistration<pcl::PointNormal, pcl::PointNormal> reg;
    reg.setSceneReferencePointSamplingRate(5);
    reg.setPositionClusteringThreshold(float(0.1 * d));
    reg.setRotationClusteringThreshold(float(30.0 / 180.0 * M_PI));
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
    if (icp_) {
      const RefineResult ref = refineIcp(model, *in.crop, pose);
      if (ref.converged)
        pose = ref.pose;
    }
    r.ok = true;
    r.pose = pose;
    r.score = supportScore(model, *in.crop, pose);
    return r;
  }

private:
  bool icp_;
  std::map<int, PpfModel> models_;
};

} // namespace

std::unique_ptr<RegistrationMethod> makePclPpfMethod(bool icp)
{
  return std::make_unique<PclPpfMethod>(icp);
}

} // namespace hocp::eval::detail
