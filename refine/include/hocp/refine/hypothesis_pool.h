#pragma once
// The hypothesis pool (doc/refine.md): candidate poses from any method (the forest's modes
// of every iteration, PPF's clusters), their 180-degree turns, near-duplicates merged, each
// refined by refineProjective() and ranked by scoreOcclusionAware().
#include <hocp/refine/occlusion_score.h>
#include <hocp/refine/projective_icp.h>

#include <vector>

namespace hocp {

/** \brief Options of refinePool(). */
struct PoolOptions {
  int max_candidates = 24;         ///< members refined at most (after merging), in the order given
  bool add_turns = true;           ///< add the best candidate's 180-degree turns about the model axes
  double merge_translation = 0.05; ///< candidates closer than this (fraction of the diameter) ...
  double merge_rotation_deg = 10;  ///< ... and this are one (the first given is kept)
  ProjectiveIcpOptions icp;        ///< the refinement
  OcclusionScoreOptions score;     ///< the ranking
  /// Tilted starts (addTiltedMembers(), not in the paper): when the best member scores
  /// below this, the best tilt_members members start again tilted by +/- tilt_deg about the
  /// camera's x and y axes through the model's origin. On a view from above the forest's
  /// rotation is often that far off, beyond the refinement's basin (about 15 degrees);
  /// chosen on the LM-O tune frames (doc/results.md, "Tilted starts"). 0: off.
  double tilt_below = 0.6;
  int tilt_members = 2; ///< best members tilted
  double tilt_deg = 40; ///< tilt, degrees
  /// Box-fitted starts (addBoxFittedMembers(), not in the paper): with score.box_margin >= 0
  /// (the box is the object's whole projection) and the best member scoring below this,
  /// the rotations of the best box_members members and their 180-degree turns start again
  /// at the translation that fills the box (boxFittedPose()). Behind an occluder the
  /// forest's centre votes land on the occluder, 1-2 diameters in front of the object; the
  /// box still says where it is. Chosen on the LM-O tune frames (doc/results.md,
  /// "Box-fitted starts"). 0: off.
  double box_below = 0.6;
  int box_members = 24; ///< best members whose rotations (and turns) start again in the box
};

/** \brief One refined member of the pool. */
struct PoolMember {
  Pose start = Pose::Identity(); ///< the candidate as given (or turned)
  Pose pose = Pose::Identity();  ///< refined
  OcclusionScore score;          ///< of the refined pose
  ProjectiveIcpResult icp;       ///< how the refinement went
  int source = 0;          ///< index of the candidate it came from (turns, tilts, box-fitted starts: their member's)
  bool turned = false;     ///< a 180-degree turn of a candidate
  bool tilted = false;     ///< a tilted start of a member (addTiltedMembers())
  bool box_fitted = false; ///< a member's rotation started in the box (addBoxFittedMembers())
};

/** \brief Merges, refines and scores `candidates` (best first as the method ranked them);
 *  returns the members best score first (ties: the order given). Deterministic.
 *  \param model the object's surface samples (refinementSamples())
 *  \param diameter the object's diameter (metres)
 *  \param depth the depth image the members are refined on and scored against
 *  \param K its intrinsics
 *  \param box the part of it that holds the object
 *  \param candidates the starting poses, model to camera
 *  \param options merging, the cap, the refinement and the score
 *  \param refined_before members of an earlier call on the same model, depth, K, box and
 *         options (or null): a start equal to one of theirs takes its refinement and score
 *         instead of computing them again, which gives the same members. */
std::vector<PoolMember> refinePool(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                   const Intrinsics& K, const Box& box, const std::vector<Pose>& candidates,
                                   const PoolOptions& options = {},
                                   const std::vector<PoolMember>* refined_before = nullptr);

/** \brief The last resort of a pool that fits badly: when the best of `members` (best first,
 *  as refinePool() returns them) scores below options.tilt_below, the best
 *  options.tilt_members members' refined poses are tilted by +/- options.tilt_deg about the
 *  camera's x and y axes through the model's origin (four starts each), refined and scored
 *  as refinePool() does, and join `members`, which come back best first (ties: the members
 *  before the tilts). Returns the number added (0 when the best scores well enough, or
 *  tilt_below is 0). Deterministic. The other parameters are refinePool()'s. */
std::size_t addTiltedMembers(const SurfaceSamples& model, double diameter, const DepthImage& depth, const Intrinsics& K,
                             const Box& box, const PoolOptions& options, std::vector<PoolMember>& members);

/** \brief Starts a pool that fits badly again where the box says the object is: when
 *  options.score.box_margin >= 0 and the best of `members` (best first, as refinePool()
 *  returns them) scores below options.box_below, the refined rotations of the best
 *  options.box_members members and their 180-degree turns about the model's axes
 *  (near-duplicate rotations once) start at boxFittedPose(), moved along the line of sight
 *  onto the depth that most of their visible samples share with the scene, and are refined
 *  and scored as refinePool() does. They join `members`, which come back best first (ties:
 *  the members before). Returns the number added. Deterministic. The other parameters are
 *  refinePool()'s. */
std::size_t addBoxFittedMembers(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                const Intrinsics& K, const Box& box, const PoolOptions& options,
                                std::vector<PoolMember>& members);

} // namespace hocp
