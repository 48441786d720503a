#pragma once
// Registration of a forest's object in a depth crop given a coarse 2D box (method.md
// section 6): the estimator and what it returns. Plain C++ core: the PCL-facing
// pcl::IterativeHoughForestRegistration wraps it. It pulls in no renderer.
#include <hocp/registration/ihf_model.h>
#include <hocp/registration/ihf_options.h>
#include <hocp/refine/hypothesis_pool.h>
#include <hocp/core/camera.h>

#include <Eigen/Core>

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace hocp {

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
  std::size_t pixels = 0;       ///< valid crop pixels this iteration saw
  /// Box-sized: 1 where this iteration's crop had depth, i.e. what clutter removal before
  /// it left (all of the box's depth at k = 0); `pixels` counts the ones.
  Image<std::uint8_t> seen;
  std::size_t patches = 0;        ///< valid patches voted
  std::size_t control_points = 0; ///< |A| of the normalised crop
  double object_scale = 0;        ///< max extent of the kept points in the cube (h^k)
};

/** \brief A pose hypothesis of one iteration. */
struct IhfHypothesis {
  Pose pose = Pose::Identity(); ///< model to camera
  double score = 0;             ///< what ranks the hypotheses: fit with verify, else votes
  double votes = 0;             ///< kernel vote mass at the mode / patches (the paper's score)
  double fit = 0;               ///< depthFit() of the hypothesis (0 without verify)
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
  Lost,
  /// Iteration 0 alone (IhfOptions::iterate_below): IhfEstimator::refine() runs the rest
  /// when the refined pool scores below iterate_below, and leaves this when it does not.
  HeldBack
};

/** \brief "failed", "iterations", "converged", "lost" or "held back": the name the tools' JSON and the
 *  Python module give an IhfStop. */
const char* ihfStopName(IhfStop stop);

/** \brief The output of IhfEstimator::estimate(). */
struct IhfResult {
  bool ok = false;                      ///< a pose was found
  std::string error;                    ///< why not, when ok is false
  IhfStop stop = IhfStop::Failed;       ///< why the iterations stopped
  Pose pose = Pose::Identity();         ///< model to camera
  double score = 0;                     ///< of the output iteration
  std::vector<IhfIteration> iterations; ///< [0] initial registration, then refinements
  /// The iteration whose pose is returned: pose == iterations[output_iteration].pose (with
  /// IhfOptions::output_best the best-scoring one, the last of equals; else the last).
  std::size_t output_iteration = 0;
  std::vector<IhfHypothesis> top; ///< top-k of the output iteration, best first
  /// Every hypothesis of every iteration: the output iteration's top first, then the depth
  /// seeds' hypotheses (IhfOptions::depth_seeds; voted by refine() when held back), then
  /// the other iterations' tops, then each centre's further rotation modes
  /// (IhfOptions::pool_rotations).
  std::vector<IhfHypothesis> pool;
  std::size_t seeded = 0;   ///< of pool, the depth seeds' hypotheses (right after top)
  Image<std::uint8_t> kept; ///< box-sized mask of the pixels left at the end
  /// Box-sized: at iteration 0, the mean over the trees of the foreground probability of
  /// the patches centred in the pixel's stride x stride cell (IhfOptions::stride); NaN in
  /// cells without a patch. A forest trained without background patches gives 1 wherever
  /// a patch is.
  Image<float> foreground;
  /// Wall clock of estimate(), and of what refine() adds to it (the held-back iterations
  /// and seeds)
  double seconds = 0;
  double seconds_seeds = 0; ///< of it, the depth seeds' votes (IhfOptions::depth_seeds)
  /// Why the crop looks implausible for this forest's object (implausibleScale()), else
  /// empty. The estimate still runs; the apps refuse such a crop unless told.
  std::string warning;
};

/** \brief Whether a crop is plausible for the forest's object, from what the forest knows:
 *  the distances it was trained at and the object's diameter. \returns empty if it is,
 *  else what is off: a median depth over ten times farther or nearer than every training
 *  distance, or a box more than 5 times or less than a tenth of the diameter across at that
 *  depth (a coarse box is about the object's size). Depth in 0.1 mm read as millimetres,
 *  which today's 5 cm - 20 m bounds let pass, is caught by both. */
std::string implausibleScale(const IhfModel& model, double median_depth, const Box& box, const Intrinsics& K);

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

  /** \brief The pool of `result` (this estimator's estimate() on the same depth, K and
   *  box) merged, refined and scored by hocp::refinePool(), best first. What estimate()
   *  held back it adds when the pool's best scores low, each at most once per result:
   *  - the refinement iterations (result.stop is IhfStop::HeldBack) when it scores below
   *    IhfOptions::iterate_below; result then holds all the iterations and the pool they
   *    give, as estimate() would without holding them back;
   *  - then the depth seeds (IhfOptions::seed_below) when it still scores below
   *    seed_below; their hypotheses go into result.pool where estimate() would put them
   *    (result.seconds_seeds says how long).
   *  The pool is refined again after each; members refined before are not refined twice.
   *  Both run on the box's points of `organized` when it is given (the points estimate()
   *  took), else on those back-projected from `depth` through K. Should the later
   *  iterations fail (where estimate() would report an error), result keeps iteration 0.
   *  Never throws: no pool, or an empty one when nothing could be refined. `samples` and
   *  `diameter` are the object's, as refinePool() takes them (e.g.
   *  hocp::refinementSamples(model()) and model().info.diameter). Thread-safe, as
   *  estimate(). */
  std::vector<PoolMember> refine(const DepthImage& depth, const Intrinsics& K, const Box& box,
                                 const SurfaceSamples& samples, double diameter, const PoolOptions& pool,
                                 IhfResult& result, const PointsView* organized = nullptr) const;

private:
  /** crop: box-sized organized points (box already clipped and non-empty). */
  IhfResult estimateCrop(std::vector<Eigen::Vector3f> crop, const Intrinsics& K, const Box& box) const;
  /** refine()'s held-back stages on the crop estimate() took: the iterations 1..k when
   *  `iterate`, then the depth seeds when `seeds_held_back` and the pool scores below
   *  seed_below (`scoresBelow`), each followed by `refineAgain` (the pool refined anew). */
  void resumeHeldBack(const DepthImage& depth, const Intrinsics& K, const Box& box, const PointsView* organized,
                      bool iterate, bool seeds_held_back, IhfResult& res,
                      const std::function<bool(double)>& scoresBelow, const std::function<void()>& refineAgain) const;

  std::shared_ptr<const IhfModel> model_;
  IhfOptions options_;
  /// Per-call working memory (HoCP bin tables, patch buffers), pooled so that repeated
  /// calls do not rebuild it; one scratch per concurrent call keeps estimate() thread-safe.
  struct Scratch;
  struct ScratchPool;
  std::shared_ptr<ScratchPool> pool_;
};

} // namespace hocp
