#pragma once
// The iterative Hough forest (method.md sections 4 and 6): training from rendered views of
// a mesh or of a point-cloud model (doc/cloud_models.md), and registration of that object
// in a depth crop given a coarse 2D box.
// Plain C++ core: the PCL-facing pcl::IterativeHoughForestRegistration wraps it.
#include <hocp/features/hocp.h>
#include <hocp/ml/hough_forest.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/mesh.h>
#include <hocp/render/view_sphere.h>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace hocp {

/** \brief How a forest is trained. Defaults follow method.md, except the patches
 *  (defaultHoCP(): g = 1/3 and the fixed window, which won on LM-O). */
struct IhfTrainingOptions {
  ViewSphereOptions views = defaultViews(); ///< camera poses the views are rendered from
  std::vector<double> scales{1.0, 1.189207, 1.414214, 1.681793, 2.0}; ///< s_i = 2^(i/4)
  int patches_per_view = 100;   ///< random patch centres per view and scale
  int N = 100;                  ///< IBS resolution
  HoCPOptions hocp = defaultHoCP(); ///< g, d, window, depth range, histogram
  int grid = 8;                 ///< depth-check cells per window side (ml/patch_store.h)
  ml::ForestOptions forest;     ///< trees, depth, split search, threads
  Intrinsics camera = Intrinsics::linemod(); ///< camera the views are rendered with
  std::uint64_t seed = 1;       ///< patch sampling and forest seed: same seed, same file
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
  /** \brief \throws hocp::Error naming the first unusable option. */
  void validate() const;
};

/** \brief What the forest knows of its object. */
struct IhfModelInfo {
  std::string name;                                   ///< the object's (mesh) name
  double diameter = 0;                                ///< metres
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();   ///< model frame point the votes aim at
};

/** \brief A trained forest with its configuration and its object (mesh or point cloud
 *  included, so one file is enough to register). Immutable after training/loading: share
 *  it read-only between estimators and threads. */
struct IhfModel {
  ml::HoughForest forest;      ///< the trees
  IhfTrainingOptions options;  ///< how it was trained
  IhfModelInfo info;           ///< diameter and vote centre of the object
  Mesh mesh;             ///< the object, when trained from a mesh
  PointCloudModel cloud; ///< the object, when trained from a point cloud (mesh is then empty)

  /** \brief Trained from a point cloud (cloud holds the object, mesh is empty). */
  bool fromCloud() const { return !cloud.empty(); }
  /** \brief The renderer training used (CloudRenderer or the mesh's DepthRenderer), for
   *  camera K; inference renders its hypotheses with it. It points into this model. */
  std::unique_ptr<ObjectRenderer> renderer(const Intrinsics& K) const;

  /** \brief Atomic write of a versioned .ihf file. */
  void save(const std::string& path) const;
  /** \throws hocp::Error for a missing, foreign, truncated, damaged or future file. */
  static std::shared_ptr<IhfModel> load(const std::string& path);
};

/** \brief Training progress: a stage ("views", "trees") with counts. */
using IhfProgress = std::function<void(const std::string& stage, std::size_t done, std::size_t total,
                                       const std::string& detail)>;

/** \brief What trainIhf() did. */
struct IhfTrainingStats {
  ///@{
  std::size_t views = 0, patches = 0; ///< views rendered and patches sampled
  ///@}
  std::size_t cluttered_views = 0;    ///< cluttered copies that showed the object
  std::size_t background_patches = 0; ///< of the patches, those labelled background
  double mean_hidden = 0;             ///< mean share of the silhouette hidden by clutter in front
  ///@{
  double seconds_views = 0, seconds_trees = 0; ///< wall clock of the two stages
  ///@}
};

/** \brief Renders the views, samples patches with labels and trains the forest.
 *  \throws hocp::Error for a mesh without faces, a mesh whose size says it is in the wrong unit
 *  (checkModelSize(): over 5 m or under 5 mm across), bad options, or no usable patches. */
std::shared_ptr<IhfModel> trainIhf(const Mesh& mesh, const IhfTrainingOptions& options,
                                   const IhfProgress& progress = {}, IhfTrainingStats* stats = nullptr);

/** \brief The same from a point-cloud model (e.g. a scan, loadPointCloudModel()): views are
 *  rendered with CloudRenderer, and the model keeps the cloud so that inference renders
 *  its hypotheses the same way. For a partial scan, restrict the views with
 *  IhfTrainingOptions::view_cone_axis / view_cone_deg to the scanned side.
 *  \throws hocp::Error for too few or non-finite points, a cloud whose size says it
 *  is in the wrong unit (checkModelSize()), bad options, an empty view
 *  cone, or no usable patches. */
std::shared_ptr<IhfModel> trainIhf(const PointCloudModel& cloud, const IhfTrainingOptions& options,
                                   const IhfProgress& progress = {}, IhfTrainingStats* stats = nullptr);

/** \brief Which crop each refinement iteration filters (paper eq. 10). */
enum class ClutterRemoval {
  Cumulative, ///< paper: each iteration filters the previous iteration's crop
  Fresh       ///< each iteration filters the original crop
};

/** \brief Inference options (method.md section 6). */
struct IhfOptions {
  int iterations = 5;          ///< k: refinement iterations after the initial registration
  ///@{
  double psi1 = 0.97, psi2 = 1.03; ///< clutter removal keeps gamma psi1 < z < beta psi2 (eq. 10)
  ///@}
  ClutterRemoval removal = ClutterRemoval::Cumulative; ///< cumulative (paper) or fresh
  /// Also keep only the dilated silhouette of the hypothesis (not in the paper). Off by
  /// default: its gain on LM-O is within the targets' spread, and on the examples' scene
  /// it leads to a wrong pose that fits the crop better (doc/results.md).
  bool silhouette_mask = false;
  int silhouette_dilation = 6;  ///< pixels
  /// Output the best-scoring iteration (default: it won on LM-O, doc/results.md); false
  /// outputs the last one, as the paper does.
  bool output_best = true;
  int stride = 6;               ///< patch centres every stride pixels (6: LM-O, doc/registration.md)
  bool depth_gate = true;       ///< |D - median| < diameter before normalising
  /// Not in the paper: the training views have the object on the optical axis, so a target
  /// seen along another ray can have its votes turned by the rotation taking +z to that ray
  /// (the box centre's). Off by default, as in the paper: on the LM-O tune frames it lost
  /// (ihf 0.745 with it, 0.780 without, 8 / 22 targets, p 0.016; doc/results.md), though on
  /// the generated demo object it helps (test Ihf.RayCorrectionTurnsTheVotesOntoTheTargetsRay).
  bool ray_correction = false;
  double translation_sigma = 0.075; ///< fraction of the diameter
  double rotation_sigma_deg = 12;   ///< rotation mean-shift bandwidth (degrees)
  int top_k = 5;                    ///< hypotheses kept (centre modes, best first)
  /// Refinement stops once clutter removal changes at most this fraction of the crop's
  /// valid pixels (0: only when it changes none; the remaining iterations are copies).
  double converge_fraction = 0;
  /// Not in the paper: rank the hypotheses of every iteration by how well their rendered
  /// depth fits the crop (depthFit()), so that a view-ambiguous object (a driller seen
  /// from the front or the back) takes the rotation the depth supports, not the one with
  /// most votes. The output score is then the fit.
  bool verify = true;
  int verify_rotations = 3;       ///< rotation modes of the strongest centre tried
  /// Rotation modes per centre kept in IhfResult::pool (beyond those ranked above), for a
  /// refinement that tries every hypothesis (hocp/refine, ihf+refine). Free: the modes are
  /// found anyway.
  int pool_rotations = 3;
  double verify_tolerance = 0.2;  ///< depth residual scale, fraction of the diameter
  /// With a forest trained on background patches (IhfTrainingOptions::background_patches):
  /// the clutter removal after iteration 0 also drops the pixels whose foreground
  /// probability (IhfResult::foreground) is below this. 0: off. A forest without background
  /// patches has probability 1 everywhere, so the option changes nothing there.
  double foreground_mask = 0;
  /// Threads one registration uses (0: every core): the patches go down the trees and the
  /// hypotheses are rendered and fitted in contiguous shares, gathered in order, so the
  /// result is the same for any number. 1 by default: a caller registering many boxes at
  /// once gets more from one box per thread.
  int threads = 1;
  /// Weight solver at test time for a forest whose descriptor needs weights (none: the one
  /// it was trained with). Lets the exact solver be measured against the fast one.
  std::optional<WeightSolver> solver;

  /** \brief Throws hocp::Error naming the first option out of its range (IhfEstimator's
   *  estimate() reports it as its error). */
  void validate() const;
};

/** \brief Sets one option by name, as the apps' --ihf-options key=value,... take it:
 *  iterations, psi1, psi2, removal (cumulative|fresh), silhouette_mask (0|1),
 *  silhouette_dilation, output_best (0|1), stride, depth_gate (0|1), translation_sigma,
 *  ray_correction (0|1), rotation_sigma_deg, top_k, verify (0|1), verify_rotations, verify_tolerance,
 *  pool_rotations, foreground_mask,
 *  converge_fraction, threads (0: every core), solver (trained|fast|exact). \throws hocp::Error naming an unknown key
 *  or a bad value. */
void setIhfOption(IhfOptions& options, const std::string& key, const std::string& value);
/** \brief Applies a comma-separated list of key=value pairs with setIhfOption(), then
 *  IhfOptions::validate(). */
void setIhfOptions(IhfOptions& options, const std::string& list);

/** \brief One iteration of IhfEstimator::estimate(): the initial registration or a
 *  refinement after clutter removal. */
struct IhfIteration {
  Pose pose = Pose::Identity(); ///< best hypothesis, model to camera
  double score = 0;             ///< its score (IhfHypothesis::score)
  double seconds = 0;           ///< wall clock of the iteration, clutter removal after it not included
  double seconds_features = 0;  ///< normalisation, lattice and HoCP of the patches
  double seconds_forest = 0;    ///< the forest pass and the votes
  double seconds_modes = 0;     ///< mean shift, and the hypotheses' rendering and fit with verify
  double seconds_verify = 0;    ///< of seconds_modes, the hypotheses' rendering and fit
  double seconds_removal = 0;   ///< rendering the output hypothesis and removing clutter (0 after the last)
  std::size_t pixels = 0;          ///< valid crop pixels this iteration saw
  std::size_t patches = 0;         ///< valid patches voted
  std::size_t control_points = 0;  ///< |A| of the normalised crop
  double object_scale = 0;         ///< max extent of the kept points in the cube (h^k)
};

/** \brief A pose hypothesis of one iteration. */
struct IhfHypothesis {
  Pose pose = Pose::Identity(); ///< model to camera
  double score = 0; ///< what ranks the hypotheses: fit with verify, else votes
  double votes = 0; ///< kernel vote mass at the mode / patches (the paper's score)
  double fit = 0;   ///< depthFit() of the hypothesis (0 without verify)
};

/** \brief Why the iterations of IhfEstimator::estimate() stopped. */
enum class IhfStop {
  Failed,     ///< no pose (IhfResult::ok is false)
  Iterations, ///< all k refinement iterations ran
  /// Clutter removal stopped changing the crop (IhfOptions::converge_fraction): the later
  /// iterations are copies of the last one computed.
  Converged,
  /// A refinement iteration found no hypothesis, or its hypothesis left the view: fewer
  /// than k + 1 iterations, the output is the best of those before.
  Lost
};

/** \brief The output of IhfEstimator::estimate(). */
struct IhfResult {
  bool ok = false;                  ///< a pose was found
  std::string error;                ///< why not, when ok is false
  IhfStop stop = IhfStop::Failed;   ///< why the iterations stopped
  Pose pose = Pose::Identity();     ///< model to camera
  double score = 0;                 ///< of the output iteration
  std::vector<IhfIteration> iterations; ///< [0] initial registration, then refinements
  std::vector<IhfHypothesis> top;       ///< top-k of the output iteration, best first
  /// Every hypothesis of every iteration: the output iteration's top first, then the other
  /// iterations' tops, then each centre's further rotation modes (IhfOptions::pool_rotations).
  std::vector<IhfHypothesis> pool;
  Image<std::uint8_t> kept;             ///< box-sized mask of the pixels left at the end
  /// Box-sized: at iteration 0, the mean over the trees of the foreground probability of
  /// the patches centred in the pixel's stride x stride cell (IhfOptions::stride); NaN in
  /// cells without a patch. A forest trained without background patches gives 1 wherever
  /// a patch is.
  Image<float> foreground;
  double seconds = 0;                   ///< wall clock of estimate()
};

/** \brief Clutter removal of paper eq. 10: of the box-sized organized points `in`, keeps
 *  those with gamma psi1 < z < beta psi2, where [gamma, beta] is the depth range of the
 *  rendered hypothesis (and, with silhouette_mask, inside its dilated silhouette); the rest
 *  become NaN. \return false (and leaves `out` = `in`) if the hypothesis renders nothing. */
bool removeClutter(const std::vector<Eigen::Vector3f>& in, const Box& box, const DepthImage& rendered,
                   const LabelImage& rendered_labels, const IhfOptions& options,
                   std::vector<Eigen::Vector3f>& out);

/** \brief How well a rendered hypothesis explains a crop, in [0, 1]: over the box pixels
 *  the hypothesis covers and the crop has depth for, the mean of max(0, 1 - (r / tol)^2)
 *  with r the depth residual. Occluders in front count as misses. 0 if nothing overlaps.
 *  \param crop box-sized organized points (NaN = no depth)
 *  \param box the crop's box in the image
 *  \param rendered the hypothesis rendered on the full image (0 = not covered)
 *  \param tolerance scale of the depth residual r (metres) */
double depthFit(const std::vector<Eigen::Vector3f>& crop, const Box& box, const DepthImage& rendered,
                double tolerance);

/** \brief Registers one object in depth crops. Thread-safe: estimate() is const and
 *  keeps its buffers local, so one estimator (or one model) serves many threads. */
class IhfEstimator {
public:
  /** \brief An estimator for one trained forest (shared, read-only).
   *  \throws hocp::Error if model is null, its forest is empty, or the forest was built for
   *  another descriptor size d or grid than model->options says. */
  IhfEstimator(std::shared_ptr<const IhfModel> model, const IhfOptions& options = {});
  /** \brief The inference options. */
  const IhfOptions& options() const { return options_; }
  /** \brief Changes the inference options (not while estimate() runs). */
  void setOptions(const IhfOptions& o) { options_ = o; }
  /** \brief The forest and its object. */
  const IhfModel& model() const { return *model_; }

  /** \brief Registers the object inside `box` of `depth` (metres, 0 = no depth). Never
   *  throws for bad data: ok = false with the reason (an empty box, a box wholly outside
   *  the image, no valid depth, depth in the wrong unit, points on a line or at one point).
   *  A box partly outside the image is clipped to it. */
  IhfResult estimate(const DepthImage& depth, const Intrinsics& K, const Box& box) const;

  /** \brief The same for an organized point image of K.width x K.height points (metres,
   *  NaN = no depth), e.g. a Kinect cloud: only the points inside `box` are used. */
  IhfResult estimate(const PointsView& organized, const Intrinsics& K, const Box& box) const;

private:
  /** crop: box-sized organized points (box already clipped and non-empty). */
  IhfResult estimateCrop(std::vector<Eigen::Vector3f> crop, const Intrinsics& K, const Box& box) const;

  std::shared_ptr<const IhfModel> model_;
  IhfOptions options_;
  /// Per-call working memory (HoCP bin tables, patch buffers), pooled so that repeated
  /// calls do not rebuild it; one scratch per concurrent call keeps estimate() thread-safe.
  struct Scratch;
  struct ScratchPool;
  std::shared_ptr<ScratchPool> pool_;
};

} // namespace hocp
