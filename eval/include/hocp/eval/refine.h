#pragma once
// The ICP refinement the baselines use (pcl-ppf+icp, fpfh-sac+icp, ...), public so that
// other methods (ihf+icp) refine exactly the same way; and the pool refinement on the depth
// image (hocp/refine) that the +refine methods share (ihf+refine, pcl-ppf+refine).
#include <hocp/eval/method.h>
#include <hocp/refine/hypothesis_pool.h>

#include <limits>

namespace hocp::eval {

/** \brief The outcome of refineWithIcp(). */
struct IcpRefinement {
  Pose pose = Pose::Identity(); ///< refined model-to-camera pose
  bool converged = false;       ///< PCL's hasConverged()
  double score = 0;             ///< fraction of crop points supported by the posed model
};

/** \brief PCL point-to-point ICP of the crop onto the model's surface samples from
 *  `initial`, with a shrinking correspondence distance relative to the diameter. */
IcpRefinement refineWithIcp(const ObjectModel& model, const pcl::PointCloud<pcl::PointXYZ>& crop, const Pose& initial);

/** \brief The model's surface samples (ObjectModel::cloud) as the refine module takes them. */
SurfaceSamples surfaceSamples(const ObjectModel& model);

/** \brief The OcclusionScoreOptions::box_margin poolOptionsFrom() leaves when the name sets
 *  none: poolOptionsFor() then takes the input's MethodInput::box_margin. */
inline constexpr double kBoxMarginOfInput = std::numeric_limits<double>::quiet_NaN();

/** \brief The pool settings of a +refine method's name (doc/eval.md): pool (members
 *  refined, 24), turns (0|1: the best candidate's 180-degree turns, 1), score_tol (inlier
 *  depth tolerance, 0.03 diameters), seen_weight (0.5), box_margin (what the box says of
 *  the object's extent, OcclusionScoreOptions::box_margin; -1: nothing; by default the
 *  input's, kBoxMarginOfInput), box_weight (0.5), tilt_below (0.6; 0: no tilted starts),
 *  tilt_members (2), tilt_deg (40), box_below (0.6; 0: no box-fitted starts), box_members (24).
 *  \throws hocp::Error naming a bad value. */
PoolOptions poolOptionsFrom(MethodOptions& options);

/** \brief `options` with the input's MethodInput::box_margin where they leave it to the
 *  input (kBoxMarginOfInput). */
PoolOptions poolOptionsFor(const PoolOptions& options, const MethodInput& input);

/** \brief Fills `r` from a refined pool (best first): the pose and score are the best
 *  member's, the hypotheses every member's; ok = false, with the reason, when it is empty. */
void takePool(const std::vector<PoolMember>& pool, MethodResult& r);

/** \brief A +refine method's result: `candidates` (best first, as the method ranked them)
 *  through refinePool(), addBoxFittedMembers() and addTiltedMembers() on the input's depth
 *  image and box. The pose is the best member's,
 *  the hypotheses are every member's, best first, and the scores are the occlusion-aware
 *  scores. ok = false, with the reason, without a depth image or candidates. `stages`
 *  holds one, "pool refine + score", with its time (also when ok is false).
 *  \param input the target (depth image, intrinsics, box, model)
 *  \param samples the model's surfaceSamples(), made once per object by the caller
 *  \param candidates the method's poses, best first
 *  \param options the pool's settings (poolOptionsFrom()) */
MethodResult refineCandidates(const MethodInput& input, const SurfaceSamples& samples,
                              const std::vector<Pose>& candidates, const PoolOptions& options = {});

} // namespace hocp::eval
