// Baselines "cv-ppf", "cv-ppf+icp" and "cv-ppf+pcl-icp": OpenCV contrib
// cv::ppf_match_3d::PPF3DDetector, refined by its own ICP (registerModelToScene) or by PCL
// ICP. Its clustering thresholds are absolute model units by default (0.05); here they
// are set relative to the diameter. Units: metres throughout (model and scene).
#include "baselines.h"

#include <opencv2/core.hpp>
#include <opencv2/surface_matching.hpp>
#include <opencv2/surface_matching/ppf_helpers.hpp>

#include <algorithm>
#include <map>

namespace hocp::eval::detail {

namespace {

constexpr std::size_t kMinScenePoints = 20;
constexpr std::size_t kTopK = 3;
constexpr double kTrainStep = 0.08;

cv::Mat toMat(const CloudPN& c)
{
  cv::Mat m(int(c.size()), 6, CV_32F);
  for (int i = 0; i < m.rows; ++i) {
    const auto& p = c[std::size_t(i)];
    float* row = m.ptr<float>(i);
    row[0] = p.x;
    row[1] = p.y;
    row[2] = p.z;
    row[3] = p.normal_x;
    row[4] = p.normal_y;
    row[5] = p.normal_z;
  }
  return m;
}

Pose toPose(const cv::Matx44d& T)
{
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      M(r, c) = T(r, c);
  Pose p(M);
  p.linear() = Eigen::Quaterniond(p.rotation()).normalized().toRotationMatrix();
  return p;
}

struct CvModel {
  std::shared_ptr<cv::ppf_match_3d::PPF3DDetector> detector;
  cv::Mat icp_model; ///< model samples (0.02 diameter) for ICP
};

class CvPpfMethod : public RegistrationMethod {
public:
  explicit CvPpfMethod(int refine) : refine_(refine) {}
  std::string name() const override
  {
    return refine_ == 0 ? "cv-ppf" : refine_ == 1 ? "cv-ppf+icp" : "cv-ppf+pcl-icp";
  }

protected:
  void train(const ObjectModel& model) override
  {
    CvModel m;
    // OpenCV samples the model on a grid of 1/step cells per bounding-box axis and takes
    // step * (bbox diagonal) as the distance step. Its hash table makes training grow
    // much faster than the pair count (demo object, 4000 samples: step 0.1 -> 1 s,
    // 0.07 -> 28 s, 0.05 -> 248 s), so the step is kTrainStep, not OpenCV's 0.05.
    m.detector = std::make_shared<cv::ppf_match_3d::PPF3DDetector>(kTrainStep, kTrainStep, 30);
    m.detector->trainModel(toMat(*model.cloud));
    // Clustering: 0.1 diameter and 15 degrees, relative to the object.
    m.detector->setSearchParams(0.1 * model.diameter, 15.0 / 180.0 * CV_PI, false);
    m.icp_model = toMat(*downsample(*model.cloud, 0.02 * model.diameter));
    models_[model.obj_id] = m;
  }

  MethodResult run(const MethodInput& in) override
  {
    MethodResult r;
    const ObjectModel& model = *in.model;
    const CvModel& m = models_.at(model.obj_id);
    const double d = model.diameter;
    // Our own scene sampling at the model's step, normals towards the camera; OpenCV's
    // own scene sampling is relative to the scene's extent, which the crop makes arbitrary.
    auto scene = sceneWithNormals(*in.crop, 0.05 * d, 0.05 * d);
    if (scene->size() < kMinScenePoints) {
      r.error = "cv-ppf: scene has " + std::to_string(scene->size()) +
                " points with normals (< " + std::to_string(kMinScenePoints) + ")";
      return r;
    }
    const cv::Mat scene_mat = toMat(*scene);
    std::vector<cv::ppf_match_3d::Pose3DPtr> results;
    // match() re-samples the scene on a grid of 1/rel cells per axis of the scene's
    // bounding box (a tiny rel allocates a huge grid and throws): choose rel so that the
    // cells are 0.03 diameter on the longest axis, finer than our 0.05 voxels.
    Eigen::Vector4f lo, hi;
    lo.setConstant(1e30f);
    hi.setConstant(-1e30f);
    for (const auto& p : scene->points) {
      lo = lo.cwiseMin(p.getVector4fMap());
      hi = hi.cwiseMax(p.getVector4fMap());
    }
    const double extent = double((hi - lo).head<3>().maxCoeff());
    const double rel = std::clamp(0.03 * d / std::max(extent, 1e-6), 0.005, 1.0);
    // Every 5th scene point is a reference point.
    m.detector->match(scene_mat, results, 1.0 / 5.0, rel);
    if (results.empty()) {
      r.error = "cv-ppf: no pose";
      return r;
    }
    if (results.size() > kTopK)
      results.resize(kTopK);
    std::vector<Pose> poses;
    if (refine_ == 1) {
      const cv::Mat dense_scene = toMat(*sceneWithNormals(*in.crop, 0.02 * d, 0.05 * d));
      cv::ppf_match_3d::ICP icp(100, 0.005f, 2.5f, 8);
      icp.registerModelToScene(m.icp_model, dense_scene, results);
    }
    for (const auto& res : results) {
      Pose p = toPose(res->pose);
      if (refine_ == 2) {
        const RefineResult ref = refineIcp(model, *in.crop, p);
        if (ref.converged)
          p = ref.pose;
      }
      if (p.matrix().allFinite())
        poses.push_back(p);
    }
    if (poses.empty()) {
      r.error = "cv-ppf: non-finite poses";
      return r;
    }
    for (const auto& p : poses)
      r.hypotheses.push_back({p, supportScore(model, *in.crop, p)});
    r.ok = true;
    r.pose = r.hypotheses.front().pose; // OpenCV's ranking (votes, or ICP residual)
    r.score = r.hypotheses.front().score;
    return r;
  }

private:
  int refine_;
  std::map<int, CvModel> models_;
};

} // namespace

std::unique_ptr<RegistrationMethod> makeCvPpfMethod(int refine)
{
  return std::make_unique<CvPpfMethod>(refine);
}

} // namespace hocp::eval::detail
