#pragma once
// Benchmark scene composition: annotated objects at their poses, a table plane fitted
// robustly from those poses, seeded distractor solids on the table; rendering of a frame
// and BOP-style per-instance statistics (scene_gt_info.json) computed by the renderer.
#include <hocp/core/camera.h>
#include <hocp/render/mesh.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/sensor_model.h>

#include <cstdint>
#include <vector>

namespace hocp {

/** \brief An annotated object in a scene (camera frame, metres). */
struct SceneObject {
  int obj_id = 0;               ///< BOP object id
  const Mesh* mesh = nullptr;   ///< not owned
  Pose pose = Pose::Identity(); ///< model to camera
};

/** \brief The plane {x : normal . x = offset}; normal points up (towards the objects). */
struct TablePlane {
  Eigen::Vector3d normal{0, -1, 0}; ///< unit, camera frame
  double offset = 0;                ///< metres
  Eigen::Vector3d centre{0, 0, 1};  ///< foot of the objects' centroid on the plane
  /// Per object (same order as the input): lowest model point along the normal, minus
  /// offset (> 0: floats above the table, < 0: sinks into it).
  std::vector<double> gaps;
  std::vector<bool> axis_inlier;   ///< +z axis used for the normal
  std::vector<bool> height_inlier; ///< lowest point used for the offset

  /** \brief Signed height of p above the plane (metres). */
  double height(const Eigen::Vector3d& p) const { return normal.dot(p) - offset; }
};

/** \brief Robustness settings of fitTablePlane(). */
struct TableFitOptions {
  /// Model axis whose mean direction is the table normal (LM-O: +z, i.e. 2).
  int up_axis = 2;
  /// Objects whose up axis deviates more than this from the robust mean are ignored for
  /// the normal (the leaning cat, the eggbox on its side).
  double max_axis_deviation_deg = 8;
  /// Lowest points farther than clamp(3 * 1.4826 * MAD, min_height_tolerance,
  /// max_height_tolerance) from their median are outliers (objects standing on
  /// something, leaning objects). Metres.
  double min_height_tolerance = 0.006;
  double max_height_tolerance = 0.015; ///< see min_height_tolerance
  /// The normal is then refined by a least-squares plane through the inliers' lowest
  /// points if they span at least min_spread in two directions and the fit stays within
  /// max_refine_deg of the axes' mean (0: no refinement).
  double max_refine_deg = 6;
  double min_spread = 0.03; ///< metres, see max_refine_deg
  /// The plane goes through the lowest point among the inliers (0) or their median (0.5),
  /// or any quantile between.
  double height_quantile = 0;
};

/** \brief Fits the table under the objects. Needs at least one object.
 *  Normal: the mean of the objects' up axes in camera coordinates, recomputed without
 *  the ones deviating more than max_axis_deviation_deg from it, flipped to point towards
 *  the camera. Support points: each object's lowest vertex along the normal; objects
 *  whose axis is an outlier or whose lowest point is outside the median +- robust band
 *  are dropped; the normal is refined by a plane through the remaining support points
 *  (see max_refine_deg) and the offset is the chosen quantile of their heights. The
 *  plane is never put at the single lowest point of all objects. */
TablePlane fitTablePlane(const std::vector<SceneObject>& objects, const TableFitOptions& options = {});

/** \brief A square table of side `size`, centred at plane.centre, in the plane. */
Mesh makeTableMesh(const TablePlane& plane, double size);

/** \brief The solids placeDistractors() chooses from. */
enum class DistractorShape { Box, Cylinder, Sphere };

/** \brief A simple solid standing on the table. mesh is in the camera frame. */
struct Distractor {
  DistractorShape shape = DistractorShape::Box; ///< which solid
  Eigen::Vector3d dims{0, 0, 0};                ///< box: x, y, z sizes; cylinder: (r, r, height); sphere: (r, r, r)
  Pose pose = Pose::Identity();                 ///< solid's frame (centred, its z along the table normal)
  Mesh mesh;                                    ///< posed, camera frame
};

/** \brief How many distractors placeDistractors() places, how large, and where. */
struct DistractorOptions {
  int count = 6;          ///< distractors wanted (0: none)
  std::uint64_t seed = 1; ///< the same seed places the same solids
  ///@{
  double min_size = 0.04, max_size = 0.14; ///< extent of a solid (metres)
  ///@}
  double clearance = 0.005; ///< minimum gap to any object or distractor
  /// Placement region in the table plane: the objects' footprint, widened sideways by
  /// side_margin and extended away from the camera by behind_margin; never nearer to the
  /// camera than the nearest object centre ("between and behind").
  ///@{
  double side_margin = 0.08, behind_margin = 0.25; ///< metres, see above
  ///@}
  int max_attempts = 400; ///< per distractor; fewer are placed if the table is too full
};

/** \brief Seeded placement. Each candidate is rejected if its oriented box (a sphere for
 *  spheres), grown by the clearance, intersects the oriented bounding box of any object's
 *  mesh or of an already placed distractor, or if its centre projects outside the image.
 *  Deterministic for a seed. */
std::vector<Distractor> placeDistractors(const std::vector<SceneObject>& objects, const TablePlane& table,
                                         const Intrinsics& K, const DistractorOptions& options);

/** \brief True if the solid (exact shape for spheres and cylinders, box otherwise)
 *  contains the camera-frame point p. */
bool distractorContains(const Distractor& d, const Eigen::Vector3d& p);

/** \brief What composeScene() adds around the annotated objects. */
struct SceneOptions {
  bool table = true;       ///< add the fitted table plane
  double table_size = 2.0; ///< side of the square table (metres)
  /// The table never hides an annotated object that sinks into it by up to this much
  /// (metres; 0: off). Some real poses sit a few cm below the fitted plane (the glue in
  /// frames 417 - 603 of LM-O: 2.5 - 3 cm; the real table was not flat there or the object
  /// stood lower); where the table covers such an object part, the object is seen, as if
  /// the table had a hole around it.
  double table_cutout_depth = 0.05;
  TableFitOptions table_fit;     ///< how the table is fitted
  DistractorOptions distractors; ///< count 0: no distractors
};

/** \brief Everything that is rendered for one frame. */
struct ComposedScene {
  std::vector<SceneObject> objects;    ///< the annotated objects, as given
  bool has_table = false;              ///< table_mesh is rendered
  TablePlane table;                    ///< fitted whenever a table or distractors are needed
  Mesh table_mesh;                     ///< camera frame
  std::vector<Distractor> distractors; ///< placed on `table`
  double table_cutout_depth = 0.05;    ///< see SceneOptions

  /** Render items: objects get labels 1..n (their index + 1), the table kTableLabel,
   *  distractors kDistractorLabel. The items point into this struct. */
  std::vector<RenderItem> items() const;
  static constexpr std::uint16_t kTableLabel = 0xFFFF;      ///< label of the table
  static constexpr std::uint16_t kDistractorLabel = 0xFFFE; ///< label of every distractor
};

/** \brief The table under the objects (fitTablePlane()) and the distractors on it
 *  (placeDistractors()), as options asks; nothing is added for no object. */
ComposedScene composeScene(const std::vector<SceneObject>& objects, const Intrinsics& K, const SceneOptions& options);

/** \brief BOP scene_gt_info statistics of one instance, computed as the BOP toolkit's
 *  calc_gt_info.py does (visib_mode "bop19"): the object is rendered alone (on a canvas
 *  large enough for its whole silhouette, so px_count_all and bbox_obj include the part
 *  outside the image); a pixel is visible if the object covers it and either the scene
 *  depth is missing there or the object's distance (along the ray, not z) is at most
 *  delta behind the scene's. Boxes as BOP's calc_2d_bbox: width = max x - min x (no +1),
 *  bbox_obj unclipped; -1s when nothing is visible. */
struct InstanceStats {
  ///@{
  Box bbox_obj{-1, -1, -1, -1}, bbox_visib{-1, -1, -1, -1}; ///< whole and visible silhouette
  ///@}
  ///@{
  int px_count_all = 0, px_count_valid = 0, px_count_visib = 0; ///< BOP's pixel counts
  ///@}
  double visib_fract = 0;         ///< px_count_visib / px_count_all (0 if nothing is rendered)
  Image<std::uint8_t> mask;       ///< full silhouette inside the image (1/0)
  Image<std::uint8_t> mask_visib; ///< visible part (1/0)
};

/** \brief Depth of one mesh alone, on the smallest canvas that holds its silhouette
 *  (clamped to 3x the image in each direction, BOP's canvas), and the canvas' offset:
 *  canvas pixel (i, j) is image pixel (i + offset_x, j + offset_y). */
struct ObjectRender {
  DepthImage depth; ///< the canvas (metres, 0 = background)
  ///@{
  int offset_x = 0, offset_y = 0; ///< image coordinates of canvas pixel (0, 0)
  ///@}
};
/** \brief Renders one mesh alone on its canvas (see ObjectRender). */
ObjectRender renderObjectAlone(const Mesh& mesh, const Pose& pose, const Intrinsics& K);

/** \brief The statistics of one instance from its render alone and the scene's depth
 *  (see InstanceStats); delta in metres. */
InstanceStats computeInstanceStats(const ObjectRender& alone, const DepthImage& scene_depth, const Intrinsics& K,
                                   double delta = 0.015);

/** \brief One rendered frame. */
struct RenderedFrame {
  DepthImage clean;                     ///< noiseless scene depth
  DepthImage depth;                     ///< after the sensor model (== clean without one)
  LabelImage labels;                    ///< of the clean render
  std::vector<InstanceStats> instances; ///< per object, visibility against `depth`
};

/** \brief Renders the composed scene, applies the sensor model (if given) and computes the
 *  statistics of every object against the final depth. */
RenderedFrame renderFrame(const ComposedScene& scene, const Intrinsics& K, const KinectV1Options* sensor,
                          double visib_delta = 0.015);

} // namespace hocp
