#pragma once
// The benchmark's targets (doc/benchmark.md "Task"): every annotated instance with
// visib_fract >= 0.1 in the chosen frames, each with a coarse 2D box: bbox_obj enlarged by
// 10% on each side and shifted by up to 5% of its size, seeded and deterministic per
// (scene, image, instance).
#include <hocp/eval/bop.h>

#include <cstdint>
#include <vector>

namespace hocp::eval {

/** \brief One benchmark target: an annotated instance and its coarse box. */
struct Target {
  ///@{
  int scene_id = 0, im_id = 0, obj_id = 0; ///< BOP scene, image and object ids
  ///@}
  int instance = 0;                ///< index of the instance in scene_gt.json of the frame
  Pose gt_pose = Pose::Identity(); ///< ground truth, model to camera
  double visib_fract = 0;          ///< from scene_gt_info.json
  Box bbox_obj;                    ///< BOP's box (may extend past the image)
  Box box;                         ///< the coarse input box, clipped to the image
};

/** \brief Image ids below this are the dev split's tune frames, the others its check frames
 *  (doc/benchmark.md "Splits": by time, since neighbouring frames of a video are alike). */
constexpr int kFirstCheckImageId = 300;

/** \brief Which frames of a split: all, the tune frames (where defaults are chosen) or the
 *  check frames (where results are reported). */
enum class FrameHalf { All, Tune, Check };

/** \brief Which targets selectTargets() keeps and how their boxes are made. */
struct TargetOptions {
  std::vector<int> objects;        ///< object ids to keep; empty = all
  std::vector<int> frames;         ///< image ids to keep; empty = all
  FrameHalf half = FrameHalf::All; ///< and of those, only the tune or the check frames
  ///@{
  /** Ground-truth depth (z of the pose's translation, metres) kept: [min_depth, max_depth];
   *  0 = no bound. The paper's protocol: 0.715 .. 0.785. */
  double min_depth = 0, max_depth = 0;
  ///@}
  double min_visib_fract = 0.1; ///< instances less visible are skipped
  std::size_t max_targets = 0;  ///< 0 = no cap; otherwise a deterministic seeded subset
  std::uint64_t seed = 0;       ///< seeds the subset and the box shifts
  double enlarge = 0.10;        ///< added on each side, fraction of the bbox_obj size
  double max_shift = 0.05;      ///< maximum shift per axis, fraction of the bbox_obj size
};

/** \brief The splitmix64 finaliser: a well-mixed 64-bit hash of x, the same everywhere. */
std::uint64_t splitmix64(std::uint64_t x);

/** \brief Deterministic uniform number in [0, 1) from a seed and three integers
 *  (splitmix64; the same on every platform and standard library). */
double hashUniform(std::uint64_t seed, int a, int b, int c, int stream);

/** \brief The coarse box of an instance: bbox_obj grown by `enlarge` * size on each side,
 *  then shifted by s * size per axis with s uniform in [-max_shift, max_shift] drawn from
 *  (seed, scene, image, instance); corners rounded outwards. Not clipped. */
Box coarseBox(const Box& bbox_obj, std::uint64_t seed, int scene_id, int im_id, int instance, double enlarge = 0.10,
              double max_shift = 0.05);

/** \brief Every target of the scenes that passes the options, ordered by
 *  (scene, image, instance). Instances without scene_gt_info are an error (their
 *  visibility is unknown). If max_targets caps the count, the kept subset is the one with
 *  the smallest hash of (seed, scene, image, instance): stable under reordering and under
 *  adding frames that do not win. \throws hocp::Error */
std::vector<Target> selectTargets(const std::vector<bop::Scene>& scenes, const TargetOptions& options);

} // namespace hocp::eval
