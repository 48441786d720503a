#pragma once
// Pose overlays shared by hocp_register, hocp_compare and hocp_bench: the depth image in
// grey, the box, the model silhouette outline of each pose in its own colour with a legend,
// optionally the ground truth outline (white) and a title strip. The PNG has the depth
// image's size and is written atomically. OpenCV stays in overlay.cpp.
#include <hocp/core/camera.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/mesh.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace hocp::apps {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
};

/** \brief Colour i of a palette of distinct colours (none white, none the box's cyan, none
 *  the removed clutter's magenta); cycles after 10. */
Rgb overlayColour(std::size_t i);

/** \brief Fills `labels` (the image size of K) with 1 where the object covers a pixel at
 *  `pose`, 0 elsewhere, and `depth` (when not null) with the object's rendered depth. */
using Silhouette = std::function<void(const Pose& pose, LabelImage& labels, DepthImage* depth)>;

/** \brief The silhouette `renderer` renders (a mesh, or a point cloud by CloudRenderer;
 *  e.g. IhfModel::renderer()). What the renderer points into must outlive the result. */
Silhouette rendererSilhouette(std::shared_ptr<const ObjectRenderer> renderer);
/** \brief A mesh with triangles, rendered (the mesh must outlive the result); a mesh of
 *  vertices only (a point-cloud model as eval::ObjectModel holds it), splatted by
 *  CloudRenderer (the points are copied). */
Silhouette objectSilhouette(const Mesh& mesh, const Intrinsics& K);

struct OverlayPose {
  Pose pose = Pose::Identity();
  std::string label; ///< legend text (iteration, method name)
  Rgb colour;
  int thickness = 1;
};

struct Overlay {
  std::string title;                ///< one line in a dark strip at the top (empty: none)
  std::optional<Box> box;           ///< cyan rectangle
  std::optional<Pose> ground_truth; ///< white outline, legend "ground truth"
  std::vector<OverlayPose> poses;   ///< drawn in order, later ones on top
  /// When the poses are of several objects (hocp_detect): the silhouette of each pose's
  /// object, one per pose. Empty: every pose is the silhouette's given to renderOverlay().
  std::vector<Silhouette> pose_silhouettes;
  /// The poses in `poses` whose silhouettes are also filled in their colour, shaded by
  /// their rendered depth (nearer is brighter): it shows which way the object faces, which
  /// an outline alone does not (a box-like object turned by 180 degrees has the same one).
  std::vector<std::size_t> shaded;
  /// Box-sized mask of the pixels clutter removal kept (IhfResult::kept, with `box`): the
  /// box's other pixels with depth are tinted magenta, legend "removed clutter".
  std::optional<Image<std::uint8_t>> kept;
  /// Show the box and as much again around it, enlarged to the image's size (the PNG keeps
  /// the depth image's size; the title says the zoom). Needs `box`.
  bool zoom = false;
};

/** \brief The overlay as an 8-bit BGR image (row-major, 3 bytes per pixel) of the depth
 *  image's size. \throws hocp::Error if the depth image and K differ in size. */
std::vector<std::uint8_t> renderOverlay(const DepthImage& depth, const Intrinsics& K, const Silhouette& silhouette,
                                        const Overlay& overlay);

/** \brief renderOverlay() written as a PNG under a temporary name and renamed to `path`.
 *  \throws hocp::Error naming the path when it cannot be written. */
void writeOverlayPng(const std::string& path, const DepthImage& depth, const Intrinsics& K,
                     const Silhouette& silhouette, const Overlay& overlay);

} // namespace hocp::apps
