#pragma once
// Private to the eval module: the baseline factories and the helpers they share.
#include <hocp/eval/method.h>

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>

namespace hocp::eval::detail {

std::unique_ptr<RegistrationMethod> makeIcpMethod();
/** What follows PCL's PPF: nothing, PCL ICP (refineIcp), or the pool refinement on the
 *  depth image (refineCandidates). */
enum class PpfRefinement { None, Icp, Pool };
/** Options (doc/eval.md): leaf, cap, rot, refs. */
std::unique_ptr<RegistrationMethod> makePclPpfMethod(PpfRefinement refinement, MethodOptions& options);
/** refine: 0 none, 1 OpenCV's ICP (registerModelToScene), 2 PCL ICP (refineIcp).
 *  Options: step, icp_scene (gated | crop). */
std::unique_ptr<RegistrationMethod> makeCvPpfMethod(int refine, MethodOptions& options);
/** Options: maxcorr, randomness. */
std::unique_ptr<RegistrationMethod> makeFpfhSacMethod(MethodOptions& options);

/** \brief Per-object preparations shared by every method object that asks for the same
 *  settings, so that pcl-ppf and pcl-ppf+icp (or two clustering thresholds) train one
 *  PPF model between them. An entry belongs to one ObjectModel (its surface cloud), not
 *  just to an object id. Thread-safe: different entries train in parallel, a second caller
 *  of one entry waits for the first. */
template <class Trained>
class SharedPreparations {
public:
  std::shared_ptr<const Trained> get(const ObjectModel& model, const std::string& settings,
                                     const std::function<std::shared_ptr<const Trained>()>& train)
  {
    std::shared_ptr<Entry> e;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto& slot = entries_[std::make_tuple(model.obj_id, settings)];
      if (!slot)
        slot = std::make_shared<Entry>();
      e = slot;
    }
    std::lock_guard<std::mutex> lock(e->mutex);
    if (!e->trained || e->cloud.lock() != model.cloud) {
      e->trained = train();
      e->cloud = model.cloud;
    }
    return e->trained;
  }

private:
  struct Entry {
    std::mutex mutex;
    std::weak_ptr<const pcl::PointCloud<pcl::PointNormal>> cloud;
    std::shared_ptr<const Trained> trained;
  };
  std::mutex mutex_;
  std::map<std::tuple<int, std::string>, std::shared_ptr<Entry>> entries_;
};

using CloudXYZ = pcl::PointCloud<pcl::PointXYZ>;
using CloudPN = pcl::PointCloud<pcl::PointNormal>;

/** \brief Voxel-grid centroids (leaf in metres). */
CloudXYZ::Ptr downsample(const CloudXYZ& cloud, double leaf);
/** \brief Voxel-grid for points with normals; normals are re-normalised, degenerate ones
 *  dropped. */
CloudPN::Ptr downsample(const CloudPN& cloud, double leaf);

/** \brief The crop downsampled to `leaf`, with normals estimated within `radius` over the
 *  full-resolution crop and oriented towards the camera (origin). Points whose normal
 *  could not be estimated are dropped, so the result is dense. */
CloudPN::Ptr sceneWithNormals(const CloudXYZ& crop, double leaf, double radius);

struct RefineResult {
  Pose pose = Pose::Identity();
  bool converged = false;
};

/** \brief PCL point-to-point ICP of the crop onto the model surface samples (scene to
 *  model, so that the unseen back of the model attracts nothing), from `initial`, with a
 *  correspondence distance halved from `start_distance` (relative to the diameter) down
 *  to 0.02. Crop points farther than 0.5 + start_distance diameters from the initial
 *  model centre are ignored. Use a large start (0.25) from a rough guess, a small one
 *  (0.1) to refine a good pose: a large one lets the table pull a correct pose away. */
RefineResult refineIcp(const ObjectModel& model, const CloudXYZ& crop, const Pose& initial,
                       double start_distance = 0.1);

/** \brief Fraction of the crop points (downsampled to 0.01 diameter) within
 *  0.03 diameter of the posed model samples: a score comparable across methods. */
double supportScore(const ObjectModel& model, const CloudXYZ& crop, const Pose& pose);

/** \brief Centre of the model's bounding box (model frame). */
Eigen::Vector3d modelCentre(const ObjectModel& model);

/** \brief The points of `cloud` within 0.5 + margin diameters of the model centre at
 *  `pose`: the scene an ICP started from that pose may use (refineIcp's gate). */
CloudPN::Ptr gateToModel(const ObjectModel& model, const CloudPN& cloud, const Pose& pose, double margin);

} // namespace hocp::eval::detail
