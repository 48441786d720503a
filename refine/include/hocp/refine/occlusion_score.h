#pragma once
// A score that understands occlusion (doc/refine.md): the posed object's visible surface
// compared with the depth image pixel by pixel. Scene in front of the model is an occluder
// (neutral); scene behind it, or no depth where the model should be seen, is a conflict.
#include <hocp/refine/projective_icp.h>

#include <optional>

namespace hocp {

/** \brief Options of scoreOcclusionAware(); the tolerance is a fraction of the diameter. */
struct OcclusionScoreOptions {
  double tolerance = 0.03;  ///< |scene - model| depth within this: an inlier
  double seen_weight = 0.5; ///< score = inlier fraction x seen fraction ^ seen_weight
  /// What the box says of the object's extent. Negative (the default): nothing, the box
  /// only bounds the pixels looked at. 0 or more: the box is the object's whole projection,
  /// occluded parts included, enlarged by this fraction of its size on each side (the coarse
  /// box of the paper and of the benchmark: 0.1). The score is then also multiplied by
  /// box_fit ^ box_weight, so that a pose fitted to an occluder in front of the object
  /// (larger, elsewhere in the box) loses to the object's pose behind it.
  double box_margin = -1;
  double box_weight = 0.5; ///< exponent of box_fit in the score (with box_margin >= 0)
};

/** \brief How the posed model's visible samples meet the depth image. */
struct OcclusionScore {
  double score = 0;           ///< inlier_fraction * seen_fraction ^ seen_weight (* box_fit ^ box_weight), in [0, 1]
  double inlier_fraction = 0; ///< inliers / (inliers + conflicts): of the model pixels not occluded
  double seen_fraction = 0;   ///< (inliers + conflicts) / visible: how much of the model is seen
  /// Intersection over union of the posed model's projected bounding box (every sample,
  /// hidden or not) and the box with its margin taken off, except on a side where the box
  /// meets the image's border (it was clipped there); both inside the image. 1 when
  /// box_margin < 0 or no sample is seen.
  double box_fit = 1;
  ///@{
  int visible = 0, inliers = 0, occluded = 0, conflicts = 0; ///< sample counts
  ///@}
};

/** \brief Scores `pose` against the depth image inside `box`. Visible samples outside the
 *  box count as not seen (a pose that leaves the box loses seen fraction). A negative
 *  depth marks a pixel that is evidence neither way (the detector's removed planes and
 *  found instances): a sample there counts as occluded. Never throws; deterministic and
 *  thread-safe. */
OcclusionScore scoreOcclusionAware(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                   const Intrinsics& K, const Box& box, const Pose& pose,
                                   const OcclusionScoreOptions& options = {});

/** \brief The pose with `rotation` whose projected samples' bounds fill the core of `box`
 *  (the box with its `margin` taken off each side, as in OcclusionScoreOptions::box_margin;
 *  a side on the image's border is left out: the box was clipped there): the same middle
 *  on the free sides, and on the axes with both sides free the same size (their mean
 *  ratio 1). This is where the box says the object is even when an occluder hides most of
 *  it. A fixed-point iteration, 20 steps at most (the last one's pose if it has not settled
 *  by then). Empty when no axis of the box has both sides free (its size then says nothing
 *  of the distance), for an empty box, a negative margin or a non-finite rotation, and when
 *  a sample would lie at or behind the camera. Deterministic. */
std::optional<Pose> boxFittedPose(const SurfaceSamples& model, const Eigen::Matrix3d& rotation, const Intrinsics& K,
                                  const Box& box, double margin, int width, int height);

} // namespace hocp
