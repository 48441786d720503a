#pragma once
// Generated objects and cluttered scenes that need no downloaded data: the demo, the
// tests and the examples use them.
#include <hocp/render/rasterizer.h>
#include <hocp/render/view_sphere.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace hocp {

/** \brief A distinctive, asymmetric object about 16 cm across (metres): an L-shaped
 *  bracket with a cylindrical knob and a wedge, so every view has a unique pose. The
 *  model frame has its origin at the bounding-box centre and +z up (it stands on z_min). */
Mesh makeDemoObject();

/** \brief How makeClutteredScene() builds its scene. */
struct ClutteredSceneOptions {
  std::uint64_t seed = 1;           ///< the same seed gives the same scene
  double camera_distance = 0.8;     ///< metres, camera to the object
  double camera_elevation_deg = 40; ///< camera above the table plane
  int distractors = 5;              ///< solids on the table around the object
  bool occluder = true;             ///< one distractor between camera and object
  double occluder_height = 0.45;    ///< mean fraction of the object's height it hides (+/- 0.15)
  double occluder_gap = 0.03;       ///< metres from the object's footprint to the occluder
  double occluder_width = 0;        ///< metres across the line of sight (0: drawn in 0.06-0.10)
  bool table = true;                ///< false: the object floats alone (no table)
};

/** \brief A table, the object standing on it at a random yaw, and distractors. */
struct ClutteredScene {
  Intrinsics K;                  ///< the camera (Intrinsics::linemod())
  Pose object_pose;              ///< model to camera (ground truth)
  std::vector<Mesh> meshes;      ///< [0] object, then table and distractors
  std::vector<RenderItem> items; ///< label 1 = object, 2 = table, 3.. = distractors
  DepthImage depth;              ///< clean render of the whole scene
  LabelImage labels;             ///< the items' labels of the clean render
  Box object_box;                ///< bbox of the object's full silhouette (alone)
  double visible_fraction = 0;   ///< visible / full silhouette pixels
};

/** \brief Builds and renders the scene (Intrinsics::linemod()). Items point into
 *  scene.meshes, so keep the returned object where it is (it is not copyable). */
std::unique_ptr<ClutteredScene> makeClutteredScene(const Mesh& object, const ClutteredSceneOptions& options = {});

} // namespace hocp
