#pragma once
// One small interface for every registration method of the benchmark (the baselines here,
// the iterative Hough forest later): per-object preparation (training, cached) and one
// estimate per target. Every method receives the same input: the organized depth image,
// K, the coarse box, the crop cloud (the valid points inside the box, shared by all
// methods) and the object model. Heavy PCL headers (features, registration) stay in the
// .cpp files; only point types appear here.
#include <hocp/core/camera.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/mesh.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

/** \brief The benchmark: methods, metrics, targets and reports (hocp_bench). */
namespace hocp::eval {

/** \brief Everything a method may know about an object. */
struct ObjectModel {
  int obj_id = 0;                               ///< BOP object id
  Mesh mesh;                                    ///< metres, model frame
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud; ///< surface samples with outward normals
  double diameter = 0;                          ///< metres (models_info)
  bool symmetric = false;                       ///< scored with ADI instead of ADD
};

/** \brief Builds an ObjectModel: `num_samples` area-uniform surface samples of the mesh
 *  (seeded, deterministic) with the triangle normals. \throws hocp::Error on an empty mesh
 *  or a non-positive diameter. */
ObjectModel makeObjectModel(int obj_id, Mesh mesh, double diameter, bool symmetric = false, int num_samples = 4000,
                            unsigned seed = 1);

/** \brief Builds an ObjectModel from a point-cloud model (a scan): its points with normals
 *  estimated over 0.05 of the diameter (as the baselines' scene normals) and its points as
 *  the vertices of a face-less mesh (the baselines take the bounding box from it). A scan
 *  has no inside to say which side is out: the normals point towards `viewpoint` (model
 *  frame; the side the scan was taken from) when given, else away from the centroid.
 *  \throws hocp::Error naming the model when every point is the same point or fewer than
 *  PointCloudModel::kMinPoints points have a normal. */
ObjectModel makeObjectModel(int obj_id, const PointCloudModel& cloud, bool symmetric = false,
                            const Eigen::Vector3f* viewpoint = nullptr);

/** \brief The input of one estimate. Pointers are non-owning and must outlive the call. */
struct MethodInput {
  const DepthImage* depth = nullptr;             ///< full organized depth image (metres, 0 = none)
  Intrinsics K;                                  ///< of the depth image
  Box box;                                       ///< coarse box (clipped to the image)
  pcl::PointCloud<pcl::PointXYZ>::ConstPtr crop; ///< valid points inside box (metres)
  const ObjectModel* model = nullptr;            ///< the object to find
  const Pose* initial_guess = nullptr;           ///< optional; methods may ignore it
  /// How the box was made: the object's whole projection, occluded parts included,
  /// enlarged by this fraction of its size on each side (hocp_bench's targets:
  /// TargetOptions::enlarge). Negative: the box says nothing of the object's extent. The
  /// pool's score uses it (OcclusionScoreOptions::box_margin, poolOptionsFor()).
  double box_margin = -1;
};

/** \brief Empty if `margin` is a MethodInput::box_margin a caller may give: -1 (the box
 *  says nothing of the object's extent) or a fraction in [0, 10]; else what is wrong with
 *  it ("expected ..., got ..."), for the caller's refusal (--box-margin, box_margin=). */
std::string boxMarginProblem(double margin);

/** \brief One pose hypothesis with its score. */
struct Hypothesis {
  Pose pose = Pose::Identity(); ///< model to camera
  double score = 0;             ///< higher = more confident
};

/** \brief Time spent in one named stage of an estimate. */
struct StageTime {
  std::string name;   ///< e.g. "forest votes"
  double seconds = 0; ///< summed over the estimate (all iterations)
};

/** \brief The output of RegistrationMethod::estimate(). */
struct MethodResult {
  bool ok = false;                    ///< a pose was found
  Pose pose = Pose::Identity();       ///< model to camera
  double score = 0;                   ///< higher = more confident (comparable within a method)
  std::vector<Hypothesis> hypotheses; ///< optional top-k, best first (includes pose)
  double seconds = 0;                 ///< wall clock of estimate()
  /// Where the time went, in pipeline order, for methods that say (the ihf methods);
  /// seconds minus their sum is what no stage claims (the call, the crop's conversion).
  std::vector<StageTime> stages;
  std::string error; ///< why ok is false
};

/** \brief A registration method. Subclasses implement train() and run(); callers use
 *  prepare() and estimate(), which cache, time and turn exceptions into ok = false. */
class RegistrationMethod {
public:
  virtual ~RegistrationMethod() = default;
  /** \brief The name the registry knows it by (e.g. "pcl-ppf+icp"). */
  virtual std::string name() const = 0;
  /** \brief Whether estimate() may run for several targets at once from several threads,
   *  with results that do not depend on what runs beside it. hocp_bench runs the others
   *  one at a time (outside their timing). */
  virtual bool concurrentEstimates() const { return false; }
  /** \brief Whether the method can find the object in the whole image, without a box
   *  around it (the whole-scene PPF baselines, the detector): what hocp_bench's localization
   *  task runs. The others need the box (the forest's unit cube is the box's). */
  virtual bool findsWithoutBox() const { return false; }

  /** \brief Per-object training, done once per obj_id (later calls return 0). Calls for
   *  different objects may run in parallel threads (hocp_bench --jobs).
   *  \return seconds spent. \throws whatever train() throws. */
  double prepare(const ObjectModel& model);
  /** \brief Whether prepare() has run for this object. */
  bool prepared(int obj_id) const;

  /** \brief Never throws: failures (including a missing prepare) give ok = false with
   *  a reason. seconds is filled in here. */
  MethodResult estimate(const MethodInput& input);

protected:
  /** \brief Per-object preparation (model descriptors, a forest, ...). May throw. Runs in
   *  parallel for different objects: store the result under preparationLock(). */
  virtual void train(const ObjectModel& model) = 0;
  /** \brief Held while train() stores what it prepared (one per method object). */
  std::unique_lock<std::mutex> preparationLock() { return std::unique_lock<std::mutex>(mutex_); }
  /** \brief Locks `m` for a step of run() that cannot run beside itself (a library object
   *  shared between threads); the wait is left out of the time estimate() reports, so
   *  that a concurrent method's time stays its own work. */
  static std::unique_lock<std::mutex> lockUntimed(std::mutex& m);
  /** \brief One estimate; may throw (estimate() turns it into ok = false). */
  virtual MethodResult run(const MethodInput& input) = 0;

private:
  std::map<int, double> trained_;
  mutable std::mutex mutex_;
};

/** \brief Settings given with a method's name: "pcl-ppf+icp:rot=20:cap=400" is the method
 *  pcl-ppf+icp with rot = 20 and cap = 400. A factory reads the keys it knows;
 *  createMethod() refuses a key no one read, naming it. */
class MethodOptions {
public:
  /** \brief Splits "name:key=value:..." into the name and its options.
   *  \throws hocp::Error on an empty key, a missing '=' or a key given twice. */
  static MethodOptions parse(const std::string& spec, std::string* name);
  /** \brief The number given for `key`, else `fallback`. \throws hocp::Error naming the
   *  key when the value is not a finite number. */
  double number(const std::string& key, double fallback);
  /** \brief The text given for `key`, else `fallback`. */
  std::string text(const std::string& key, const std::string& fallback);
  /** \brief No option was given. */
  bool empty() const { return values_.empty(); }
  /** \brief The keys no number()/text() call has read. */
  std::vector<std::string> unread() const;
  /** \brief Every key not read yet with its value, now marked read (a method that passes
   *  its settings on, as the ihf methods pass them to hocp::setIhfOption). */
  std::vector<std::pair<std::string, std::string>> takeUnread();

private:
  std::map<std::string, std::string> values_;
  std::map<std::string, bool> read_;
};

/** \brief Makes a fresh method object from the options given with its name. */
using MethodFactory = std::function<std::unique_ptr<RegistrationMethod>(MethodOptions&)>;

/** \brief Adds (or replaces) a factory. The built-in baselines are registered on first
 *  use of the registry: icp, pcl-ppf, pcl-ppf+icp, cv-ppf, cv-ppf+icp, cv-ppf+pcl-icp,
 *  fpfh-sac+icp (their options: doc/eval.md). */
void registerMethod(const std::string& name, MethodFactory factory);
/** \brief Adds a factory for a method without options (a name with options is refused). */
void registerMethod(const std::string& name, std::function<std::unique_ptr<RegistrationMethod>()> factory);
/** \brief The method named by `spec` ("name" or "name:key=value:..."). \throws hocp::Error
 *  naming the known methods when the name is unknown, or the option that the method does
 *  not know or cannot use. */
std::unique_ptr<RegistrationMethod> createMethod(const std::string& spec);
/** \brief The registered names: the built-in ones, then the added ones, in order. */
std::vector<std::string> methodNames();

} // namespace hocp::eval
