#pragma once
// A score that understands occlusion (doc/refine.md): the posed object's visible surface
// compared with the depth image pixel by pixel. Scene in front of the model is an occluder
// (neutral); scene behind it, or no depth where the model should be seen, is a conflict.
#include <hocp/refine/projective_icp.h>

namespace hocp {

/** \brief Options of scoreOcclusionAware(); the tolerance is a fraction of the diameter. */
struct OcclusionScoreOptions {
  double tolerance = 0.03;  ///< |scene - model| depth within this: an inlier
  double seen_weight = 0.5; ///< score = inlier fraction x seen fraction ^ seen_weight
};

/** \brief How the posed model's visible samples meet the depth image. */
struct OcclusionScore {
  double score = 0;           ///< inlier_fraction * seen_fraction ^ seen_weight, in [0, 1]
  double inlier_fraction = 0; ///< inliers / (inliers + conflicts): of the model pixels not occluded
  double seen_fraction = 0;   ///< (inliers + conflicts) / visible: how much of the model is seen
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

} // namespace hocp
