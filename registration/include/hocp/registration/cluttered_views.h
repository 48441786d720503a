#pragma once
// Training views with clutter (issue 15): the object as a rendered view shows it, on a
// table, beside solids, behind an occluder that hides a chosen share of its silhouette,
// through the Kinect sensor model; the crop is a coarse box about the full silhouette, as
// the benchmark gives it. Training renders them (IhfTrainingOptions::occlusion); tests and
// tools may too.
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/rasterizer.h>

#include <cstdint>
#include <string>
#include <vector>

namespace hocp {

/** \brief The labels of a cluttered view. */
enum ClutterLabel : std::uint16_t {
  kNothing = 0, ///< no surface
  kObject = 1,  ///< the object is the nearest surface
  kClutter = 2  ///< table, solids or occluder
};

/** \brief One cluttered training view. */
struct ClutteredView {
  DepthImage depth; ///< sensor-model depth of the whole view
  /// kObject where the object is the nearest surface, kClutter where clutter is, kNothing
  /// where no surface is. From the clean render: the sensor model may move edge depths, so
  /// a pixel or two along the object's outline can be labelled object and hold clutter.
  LabelImage labels;
  Box box;              ///< coarse box about the object's full silhouette, clipped to the image
  double hidden = 0;    ///< share of the silhouette something nearer covers (occluder, solids, table)
  std::string occluder; ///< "box", the name of the occluder mesh used, or "" (none)
};

/** \brief What the object is and how much clutter it gets. */
struct ClutterSpec {
  double diameter = 0;                              ///< metres
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(); ///< model frame
  double floor_z = 0;                               ///< model-frame height the object stands on (the table's)
  /// The box occluder hides U(0, max_hidden) of the silhouette; a mesh occluder at most
  /// about max_hidden + 0.05; a solid beside the object may hide more.
  double max_hidden = 0.7;
  /// Other objects (metres, not owned): when given, half of the views are occluded by one
  /// of them, turned at random, in front of the object and shifted off its centre, instead
  /// of by the box; how much it hides then follows from where it lands (at most about
  /// max_hidden: a placement hiding more is moved outwards).
  const std::vector<Mesh>* occluder_meshes = nullptr;
};

/** \brief Renders view `object_to_camera` of the object with seeded clutter. False when the
 *  object is not in view. Deterministic for the seed. The table is left out when the camera
 *  is below it. \throws hocp::Error if `object` draws images of another size than K's. */
bool renderClutteredView(const ObjectRenderer& object, const Pose& object_to_camera, const Intrinsics& K,
                         const ClutterSpec& spec, std::uint64_t seed, ClutteredView& out);

} // namespace hocp
