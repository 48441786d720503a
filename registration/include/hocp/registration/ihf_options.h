#pragma once
// The iterative Hough forest's inference options (method.md section 6), and setting them
// by name as the apps' --ihf-options take them.
#include <hocp/features/hocp.h>

#include <optional>
#include <string>
#include <vector>

namespace hocp {

/** \brief Which crop each refinement iteration filters (paper eq. 10). */
enum class ClutterRemoval {
  Cumulative, ///< paper: each iteration filters the previous iteration's crop
  Fresh       ///< each iteration filters the original crop
};

/** \brief Inference options (method.md section 6). */
struct IhfOptions {
  int iterations = 5; ///< k: refinement iterations after the initial registration
  /// Not in the paper: with this > 0, estimate() runs iteration 0 alone, and
  /// IhfEstimator::refine() runs the k refinement iterations only when iteration 0's refined
  /// pool scores below this: a pose that fits well needs no clutter removed. Then the pool
  /// is exactly the one estimate() gives with all the iterations. On the LM-O tune frames
  /// no target that iteration 0's pool scored at 0.5 or more was won by the iterations, and
  /// 80% of them score 0.6 or more (doc/results.md, "Iterations held back"). Only a caller
  /// that refines the pool can judge it, so 0 (off) here; the refining callers start at
  /// kRefinedIterateBelow.
  double iterate_below = 0;
  ///@{
  double psi1 = 0.97, psi2 = 1.03; ///< clutter removal keeps gamma psi1 < z < beta psi2 (eq. 10)
  ///@}
  ClutterRemoval removal = ClutterRemoval::Cumulative; ///< cumulative (paper) or fresh
  /// Also keep only the dilated silhouette of the hypothesis (not in the paper). Off by
  /// default: its gain on LM-O is within the targets' spread, and on the examples' scene
  /// it leads to a wrong pose that fits the crop better (doc/results.md).
  bool silhouette_mask = false;
  int silhouette_dilation = 6; ///< pixels
  /// Output the best-scoring iteration (default: it won on LM-O, doc/results.md); false
  /// outputs the last one, as the paper does.
  bool output_best = true;
  int stride = 6;         ///< patch centres every stride pixels (6: LM-O, doc/registration.md)
  bool depth_gate = true; ///< |D - median| < diameter before normalising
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
  int verify_rotations = 3; ///< rotation modes of the strongest centre tried
  /// Rotation modes per centre kept in IhfResult::pool (beyond those ranked above), for a
  /// refinement that tries every hypothesis (hocp/refine, ihf+refine). Free: the modes are
  /// found anyway.
  int pool_rotations = 3;
  double verify_tolerance = 0.2; ///< depth residual scale, fraction of the diameter
  /// Not in the paper: depth seeds, for a target behind an occluder. The depth gate centres
  /// on the box's median depth, which is the occluder's when it fills most of the box (on
  /// the LM-O tune frames the targets below half visibility lie a median 1.3 diameters
  /// behind it). Seed j = 1..depth_seeds votes once more on the box's points within a
  /// diameter of the median + j x seed_step diameters; its best hypotheses join
  /// IhfResult::pool, right after the output iteration's. Only a caller that refines the
  /// pool gains from them, so 0 (off) here; the refining callers start at
  /// kRefinedDepthSeeds (IterativeHoughForestRegistration, hocp_bench's ihf+refine).
  /// Held back (seed_below > 0, the default), only IhfEstimator::refine() votes them.
  int depth_seeds = 0;
  double seed_step = 1.0;   ///< seed spacing, in diameters behind the box's median depth
  int seed_hypotheses = 10; ///< hypotheses of each seed kept in the pool (its best first)
  /// With this > 0, estimate() leaves the seeds out, and IhfEstimator::refine() votes them
  /// only when the refined pool's best scores below this: a pose that fits well needs no
  /// other depth. On the LM-O tune frames every target the seeds won scored below 0.57
  /// without them, and 75% of the targets score above 0.6 (doc/results.md). 0: estimate()
  /// votes them always.
  double seed_below = 0.6;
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

/** \brief The depth seeds (IhfOptions::depth_seeds) of the callers that refine the pool,
 *  chosen on the LM-O tune frames (doc/results.md, "Depth seeds"). */
inline constexpr int kRefinedDepthSeeds = 1;

/** \brief The IhfOptions::iterate_below of the callers that refine the pool, chosen on the
 *  LM-O tune frames (doc/results.md, "Iterations held back"). */
inline constexpr double kRefinedIterateBelow = 0.6;

/** \brief IhfOptions' defaults for a caller that refines the pool (depth_seeds =
 *  kRefinedDepthSeeds, iterate_below = kRefinedIterateBelow): where
 *  IterativeHoughForestRegistration and ihf+refine start. */
inline IhfOptions refiningIhfOptions()
{
  IhfOptions o;
  o.depth_seeds = kRefinedDepthSeeds;
  o.iterate_below = kRefinedIterateBelow;
  return o;
}

/** \brief For a caller that does not refine the pool with IhfEstimator::refine() (which
 *  alone resumes held-back iterations): \throws hocp::Error naming IhfOptions::iterate_below
 *  when it is above 0, and `who`, the caller, in the reason. */
void refuseHeldBackIterations(const IhfOptions& options, const std::string& who);

/** \brief Sets one option by name, as the apps' --ihf-options key=value,... take it:
 *  iterations, iterate_below, psi1, psi2, removal (cumulative|fresh), silhouette_mask (0|1),
 *  silhouette_dilation, output_best (0|1), stride, depth_gate (0|1), translation_sigma,
 *  ray_correction (0|1), rotation_sigma_deg, top_k, verify (0|1), verify_rotations, verify_tolerance,
 *  pool_rotations, depth_seeds, seed_step, seed_hypotheses, seed_below, foreground_mask,
 *  converge_fraction, threads (0: every core), solver (trained|multilevel|least_squares, or the older fast|exact). \throws hocp::Error naming an unknown key
 *  or a value that is not of the key's type; ranges are IhfOptions::validate()'s, which
 *  setIhfOptions() and IhfEstimator::estimate() run. */
void setIhfOption(IhfOptions& options, const std::string& key, const std::string& value);
/** \brief Applies a comma-separated list of key=value pairs with setIhfOption(), then
 *  IhfOptions::validate(). */
void setIhfOptions(IhfOptions& options, const std::string& list);
/** \brief Every key setIhfOption() takes, in the order IhfOptions declares them (one table
 *  serves the setter, this list and ihfOptionsString()). */
std::vector<std::string> ihfOptionKeys();
/** \brief Every option as key=value,... : setIhfOptions() on default options reads it back
 *  to `options` exactly (numbers are written with the digits that round-trip). */
std::string ihfOptionsString(const IhfOptions& options);

} // namespace hocp
