#pragma once
// Software z-buffer rasteriser: headless, deterministic, perspective-correct depth.
#include <hocp/core/camera.h>
#include <hocp/render/mesh.h>

#include <vector>

namespace hocp {

/** \brief One mesh at one pose in a scene. label is written into the label image. */
struct RenderItem {
  const Mesh* mesh = nullptr;   ///< not owned; must outlive the render call
  Pose pose = Pose::Identity(); ///< model to camera
  std::uint16_t label = 1;      ///< written where this item is the nearest surface
};

/** \brief Renders depth (z along the optical axis, metres) and instance labels.
 *  Pixels are sampled at their centres as set by Intrinsics::pixel_center. Triangles
 *  are rendered two-sided and clipped against the near plane. */
class DepthRenderer {
public:
  /** \brief A renderer for camera K; nothing nearer than near_plane (metres) is drawn.
   *  \throws hocp::Error for invalid intrinsics or a near plane <= 0. */
  explicit DepthRenderer(const Intrinsics& K, double near_plane = 0.05);

  /** \brief The camera this renderer draws with. */
  const Intrinsics& intrinsics() const { return K_; }

  /** \brief Renders the items; pixels nothing covers get depth 0 and label 0.
   *  \param items meshes and their poses (items without a mesh are skipped)
   *  \param[out] depth resized to the image and overwritten
   *  \param[out] labels optional per-pixel label of the nearest item. */
  void render(const std::vector<RenderItem>& items, DepthImage& depth, LabelImage* labels = nullptr) const;

  /** \brief Renders only the pixels of `box` (clipped to the image) into images of the
   *  clipped box's size: pixel (x, y) is render()'s pixel (box.x + x, box.y + y), exactly.
   *  What a caller comparing a render with a crop needs, without clearing a whole frame. */
  void renderBox(const std::vector<RenderItem>& items, const Box& box, DepthImage& depth,
                 LabelImage* labels = nullptr) const;

  /** \brief Convenience: one mesh at one pose. */
  DepthImage render(const Mesh& mesh, const Pose& pose) const;

private:
  void rasterize(const RenderItem& item, const Box& viewport, DepthImage& depth, LabelImage* labels) const;
  Intrinsics K_;
  double near_;
};

/** \brief Smallest box holding every pixel with a nonzero label equal to `label`
 *  (label 0: every pixel with depth). Empty box if there is none. */
Box labelBox(const LabelImage& labels, std::uint16_t label);

} // namespace hocp
