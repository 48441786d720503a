#pragma once
// A trained iterative Hough forest and how it was trained (method.md section 4): the
// training options, the object it knows, and the versioned .ihf file.
#include <hocp/features/hocp.h>
#include <hocp/ml/hough_forest.h>
#include <hocp/render/mesh.h>
#include <hocp/render/point_cloud_model.h>
#include <hocp/render/view_sphere.h>

#include <memory>
#include <string>
#include <vector>

namespace hocp {

class ObjectRenderer; // hocp/render/cloud_renderer.h

/** \brief How a forest is trained. Defaults follow method.md, except the patches
 *  (defaultHoCP(): g = 1/3 and the fixed window, which won on LM-O). */
struct IhfTrainingOptions {
  ViewSphereOptions views = defaultViews();                           ///< camera poses the views are rendered from
  std::vector<double> scales{1.0, 1.189207, 1.414214, 1.681793, 2.0}; ///< s_i = 2^(i/4)
  int patches_per_view = 100;                                         ///< random patch centres per view and scale
  int N = 100;                                                        ///< IBS resolution
  HoCPOptions hocp = defaultHoCP();                                   ///< g, d, window, depth range, histogram
  int grid = 8;                              ///< depth-check cells per window side (ml/patch_store.h)
  ml::ForestOptions forest;                  ///< trees, depth, split search, threads
  Intrinsics camera = Intrinsics::linemod(); ///< camera the views are rendered with
  std::uint64_t seed = 1;                    ///< patch sampling and forest seed: same seed, same file
  /// Only the views whose direction (model frame, from the centre to the camera) is within
  /// view_cone_deg of view_cone_axis are rendered: a partial scan is only valid near the
  /// side it was scanned from. 180 (the default) keeps every view.
  Eigen::Vector3d view_cone_axis = Eigen::Vector3d::UnitZ();
  double view_cone_deg = 180; ///< half-angle of the view cone (degrees), see view_cone_axis
  /// Clutter (issue 15, off by default: the paper trains on the object alone). With
  /// occlusion > 0 or background_patches > 0 every view is rendered a second time on a
  /// table (model +z up; none when the camera is below it), beside solids, behind an
  /// occluder hiding U(0, occlusion) of the
  /// silhouette, through the Kinect sensor model; that copy is cropped by a coarse box about
  /// the full silhouette and normalised as a test crop is (depth gate on, clutter in the
  /// cube) at each of clutter_scales. Its object patches keep their labels; up to
  /// background_patches patches per scale centred on clutter are labelled background (the forest then learns the
  /// foreground probability). Seeded by `seed`.
  double occlusion = 0;
  int background_patches = 0; ///< background patches per cluttered view and scale (0: none)
  /// The scales the cluttered copies are normalised at (a subset of what `scales` means;
  /// each >= 1). Default: s = 1 only, the scale a test crop is normalised at; the clean
  /// views keep every scale of `scales`.
  std::vector<double> clutter_scales{1.0};
  /// Other objects (metres) that may occlude this one in the cluttered copies: half of
  /// the copies put one of them in front instead of the box (ClutterSpec::occluder_meshes).
  /// Only their names are stored in the forest file; a loaded model has them without faces.
  std::vector<Mesh> occluder_meshes;
  /** \brief The views get a cluttered copy (occlusion or background patches asked for). */
  bool clutteredViews() const { return occlusion > 0 || background_patches > 0; }

  /** \brief Level-2 sphere from 10 degrees below the horizon, rolls -45..45 by 15, 0.75 m. */
  static ViewSphereOptions defaultViews();
  /** \brief HoCPOptions with g = 1/3 and the fixed window w = g N: together they won the
   *  LM-O study (doc/results.md). HoCPOptions' own defaults stay the paper's (g = 1/2, the
   *  paper window). */
  static HoCPOptions defaultHoCP();
  /** \brief A small forest that trains in well under a minute (N = 48, d = 128, three
   *  scales, rolls -30..30, one distance): the demo's and the tests' configuration. It keeps
   *  the paper's g = 1/2 and window: the study that chose the defaults ran at N = 100. */
  static IhfTrainingOptions quick(double distance);
  /** \brief The paper's configuration: the defaults with the paper's g = 1/2 and patch
   *  window (HoCPOptions' own defaults), the base of the training study (doc/results.md). */
  static IhfTrainingOptions paper();
  /** \brief A configuration by name, as hocp_train --preset and the Python module take it:
   *  "quick" (quick(distance)), "default" or "paper".
   *  \throws std::invalid_argument "preset must be quick, default or paper, not '...'". */
  static IhfTrainingOptions preset(const std::string& name, double distance);
  /** \brief \throws hocp::Error naming the first unusable option. */
  void validate() const;
};

/** \brief A training option by its names: where the .ihf header records it and the
 *  hocp_train flag that sets it. */
struct TrainingOptionField {
  std::string key;        ///< its place in the header ("hocp/g" is header["hocp"]["g"])
  std::string flag;       ///< hocp_train's flag without "--" ("g"); empty: none
  std::string value_name; ///< the flag's value in --help ("G"; empty for a choice: its names)
  std::string help;       ///< what it sets
};

/** \brief The training options declared once: every option the .ihf header records as a
 *  plain value, in the order the header's writer and reader, hocp_train's flags and its
 *  --help (with the defaults as trainingOptionText() of IhfTrainingOptions{}) read them. */
const std::vector<TrainingOptionField>& trainingOptionFields();

/** \brief Sets the option at `key` from text: a number, a comma-separated list, or a
 *  choice's name (hocp::choiceName()). \throws hocp::Error naming `what` (default
 *  "training option <key>") and the value, or an unknown key with the keys there are. */
void setTrainingOption(IhfTrainingOptions& o, const std::string& key, const std::string& value,
                       const std::string& what = "");

/** \brief The option at `key` as text that setTrainingOption() reads back exactly.
 *  \throws hocp::Error for an unknown key. */
std::string trainingOptionText(const IhfTrainingOptions& o, const std::string& key);

/** \brief What the forest knows of its object. */
struct IhfModelInfo {
  std::string name;                                 ///< the object's (mesh) name
  double diameter = 0;                              ///< metres
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(); ///< model frame point the votes aim at
};

/** \brief A trained forest with its configuration and its object (mesh or point cloud
 *  included, so one file is enough to register). Immutable after training/loading: share
 *  it read-only between estimators and threads. */
struct IhfModel {
  ml::HoughForest forest;     ///< the trees
  IhfTrainingOptions options; ///< how it was trained
  IhfModelInfo info;          ///< diameter and vote centre of the object
  Mesh mesh;                  ///< the object, when trained from a mesh
  PointCloudModel cloud;      ///< the object, when trained from a point cloud (mesh is then empty)

  /** \brief Trained from a point cloud (cloud holds the object, mesh is empty). */
  bool fromCloud() const { return !cloud.empty(); }
  /** \brief The object's points (model frame, metres) for either kind of forest: the
   *  cloud's points, or the mesh's vertices (e.g. for ADD, or a model cloud for ICP). */
  const std::vector<Eigen::Vector3f>& points() const { return fromCloud() ? cloud.points : mesh.vertices; }
  /** \brief The renderer training used (CloudRenderer or the mesh's DepthRenderer), for
   *  camera K; inference renders its hypotheses with it. It points into this model. */
  std::unique_ptr<ObjectRenderer> renderer(const Intrinsics& K) const;

  /** \brief Atomic write of a versioned .ihf file. */
  void save(const std::string& path) const;
  /** \throws hocp::Error for a missing, foreign, truncated, damaged or future file. */
  static std::shared_ptr<IhfModel> load(const std::string& path);
};

struct SurfaceSamples; // hocp/refine/surface_samples.h

/** \brief The surface samples a forest's poses are refined and scored with (the PCL
 *  wrapper's pool, the detector): 4000 points of the mesh with normals, seed 1; null for a
 *  forest trained from a point cloud, which has no surface to sample. */
std::shared_ptr<const SurfaceSamples> refinementSamples(const IhfModel& forest);

} // namespace hocp
