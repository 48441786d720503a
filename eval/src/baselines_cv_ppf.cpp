// Baselines "cv-ppf", "cv-ppf+icp" and "cv-ppf+pcl-icp": OpenCV contrib
// cv::ppf_match_3d::PPF3DDetector, refined by its own ICP (registerModelToScene) or by PCL
// ICP. Its clustering thresholds are absolute model units by default (0.05); here they
// are set relative to the diameter. Units: metres throughout (model and scene).
//
// Options (method name "cv-ppf:key=value:..."; doc/eval.md):
//   step       OpenCV's relative sampling and distance step of training (0.05, its
//              default; earlier reports used the cheaper 0.08)
//   icp_scene  what OpenCV's ICP (cv-ppf+icp) aligns to: "gated", the scene points near
//              each pose's model, as refineIcp sees them (default), or "crop", the whole
//              crop (earlier reports)
#include "baselines.h"

#include <opencv2/core.hpp>
#include <opencv2/surface_matching.hpp>
#include <opencv2/surface_matching/ppf_helpers.hpp>

#include <algorithm>
#include <map>
#include <mutex>

namespace hocp::eval::detail {

namespace {

constexpr std::size_t kMinScenePoints = 20;
constexpr std::size_t kTopK = 3;

struct CvSettings {
  double step = 0.05; ///< OpenCV's default relative sampling / distance step
  bool gated_icp_scene = true;
};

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
  std::unique_ptr<std::mutex> match_mutex = std::make_unique<std::mutex>(); ///< match() writes members
  cv::Mat icp_model;                                                        ///< model samples (0.02 diameter) for ICP
};

SharedPreparations<CvModel>& sharedModels()
{
  static SharedPreparations<CvModel> models;
  return models;
}

std::shared_ptr<const CvModel> trainCvPpf(const ObjectModel& model, const CvSettings& s)
{
  auto m = std::make_shared<CvModel>();
  // OpenCV samples the model on a grid of 1/step cells per bounding-box axis and takes
  // step * (bbox diagonal) as the distance step. Its hash table makes training grow
  // much faster than the pair count (demo object, 4000 samples: step 0.1 -> 1 s,
  // 0.07 -> 28 s, 0.05 -> 248 s).
  m->detector = std::make_shared<cv::ppf_match_3d::PPF3DDetector>(s.step, s.step, 30);
  m->detector->trainModel(toMat(*model.cloud));
  // Clustering: 0.1 diameter and 15 degrees, relative to the object.
  m->detector->setSearchParams(0.1 * model.diameter, 15.0 / 180.0 * CV_PI, false);
  m->icp_model = toMat(*downsample(*model.cloud, 0.02 * model.diameter));
  return m;
}

class CvPpfMethod : public RegistrationMethod {
public:
  CvPpfMethod(int refine, const CvSettings& settings) : refine_(refine), settings_(settings) {}
  std::string name() const override { return refine_ == 0 ? "cv-ppf" : refine_ == 1 ? "cv-ppf+icp" : "cv-ppf+pcl-icp"; }
  // Only PPF3DDetector::match() writes shared state (the detector's members); it runs
  // under the model's mutex, whose wait is not timed.
  bool concurrentEstimates() const override { return true; }
  // Global: the model is matched against the whole crop, which may be the whole image.
  bool findsWithoutBox() const override { return true; }

protected:
  void train(const ObjectModel& model) override
  {
    auto trained =
        sharedModels().get(model, std::to_string(settings_.step), [&] { return trainCvPpf(model, settings_); });
    const auto lock = preparationLock();
    models_[model.obj_id] = std::move(trained);
  }

  MethodResult run(const MethodInput& in) override
  {
    MethodResult r;
    const ObjectModel& model = *in.model;
    const CvModel& m = *models_.at(model.obj_id);
    const double d = model.diameter;
    // Our own scene sampling at the model's step, normals towards the camera; OpenCV's
    // own scene sampling is relative to the scene's extent, which the crop makes arbitrary.
    auto scene = sceneWithNormals(*in.crop, 0.05 * d, 0.05 * d);
    if (scene->size() < kMinScenePoints) {
      r.error = "cv-ppf: scene has " + std::to_string(scene->size()) + " points with normals (< " +
                std::to_string(kMinScenePoints) + ")";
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
    {
      const auto lock = lockUntimed(*m.match_mutex); // the methods share the detector
      m.detector->match(scene_mat, results, 1.0 / 5.0, rel);
    }
    if (results.empty()) {
      r.error = "cv-ppf: no pose";
      return r;
    }
    if (results.size() > kTopK)
      results.resize(kTopK);
    std::vector<Pose> poses;
    if (refine_ == 1) {
      const CloudPN::Ptr dense_scene = sceneWithNormals(*in.crop, 0.02 * d, 0.05 * d);
      cv::ppf_match_3d::ICP icp(100, 0.005f, 2.5f, 8);
      if (!settings_.gated_icp_scene)
        icp.registerModelToScene(m.icp_model, toMat(*dense_scene), results);
      else
        for (auto& res : results) {
          // Each pose's ICP sees the scene near its model, as PCL's refinement does.
          const CloudPN::Ptr gated = gateToModel(model, *dense_scene, toPose(res->pose), 0.1);
          if (gated->size() < kMinScenePoints)
            continue;
          std::vector<cv::ppf_match_3d::Pose3DPtr> one{res};
          icp.registerModelToScene(m.icp_model, toMat(*gated), one);
        }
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
  CvSettings settings_;
  std::map<int, std::shared_ptr<const CvModel>> models_;
};

} // namespace

std::unique_ptr<RegistrationMethod> makeCvPpfMethod(int refine, MethodOptions& o)
{
  CvSettings s;
  s.step = o.number("step", s.step);
  if (!(s.step >= 0.02 && s.step <= 0.5))
    throw Error("cv-ppf: step must be in [0.02, 0.5], got " + std::to_string(s.step));
  const std::string scene = o.text("icp_scene", "gated");
  if (scene != "gated" && scene != "crop")
    throw Error("cv-ppf: icp_scene must be 'gated' or 'crop', got '" + scene + "'");
  if (refine != 1 && scene != "gated")
    throw Error("cv-ppf: icp_scene applies to cv-ppf+icp only (OpenCV's ICP)");
  s.gated_icp_scene = scene == "gated";
  return std::make_unique<CvPpfMethod>(refine, s);
}

} // namespace hocp::eval::detail
