#pragma once
// "Render this object at this pose", for an object given as a triangle mesh or as a point
// cloud (a scan). Training and inference render through ObjectRenderer and do not care
// which of the two the object is. PCL stays in the .cpp (pcl::RangeImagePlanar).
#include <hocp/render/mesh.h>
#include <hocp/render/point_cloud_model.h>
#include <hocp/render/rasterizer.h>

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace hocp {

/** \brief Renders one object at a pose: depth (z along the optical axis, metres, 0 where
 *  the object is not) and label 1 on the object's pixels, full images of intrinsics(). */
class ObjectRenderer {
public:
  virtual ~ObjectRenderer() = default;
  /** \brief The camera the images are rendered for. */
  virtual const Intrinsics& intrinsics() const = 0;
  /** \brief Renders the object at `pose`.
   *  \param pose model to camera
   *  \param[out] depth the full image, overwritten
   *  \param[out] labels optional; 1 on the object, 0 elsewhere. */
  virtual void render(const Pose& pose, DepthImage& depth, LabelImage* labels = nullptr) const = 0;
  /** \brief Only the pixels of `box` (clipped to the image), in images of its size: pixel
   *  (x, y) is render()'s pixel (box.x + x, box.y + y). This default renders the whole
   *  image and copies the box out; the mesh renderer draws the box alone. */
  virtual void renderBox(const Pose& pose, const Box& box, DepthImage& depth, LabelImage* labels = nullptr) const;
};

/** \brief The mesh path: DepthRenderer on one mesh. The mesh must outlive the renderer. */
class MeshObjectRenderer final : public ObjectRenderer {
public:
  /** \brief Renders `mesh` (not copied) for camera K. \throws hocp::Error for unusable
   *  intrinsics. */
  MeshObjectRenderer(const Mesh& mesh, const Intrinsics& K) : mesh_(&mesh), renderer_(K) {}
  const Intrinsics& intrinsics() const override { return renderer_.intrinsics(); }
  void render(const Pose& pose, DepthImage& depth, LabelImage* labels = nullptr) const override
  {
    renderer_.render({RenderItem{mesh_, pose, 1}}, depth, labels);
  }
  void renderBox(const Pose& pose, const Box& box, DepthImage& depth, LabelImage* labels = nullptr) const override
  {
    renderer_.renderBox({RenderItem{mesh_, pose, 1}}, box, depth, labels);
  }

private:
  const Mesh* mesh_;
  DepthRenderer renderer_;
};

/** \brief The point-cloud path. Projection and z-buffer are pcl::RangeImagePlanar's
 *  (createFromPointCloudWithFixedSize on the window the posed points project to, with the
 *  principal point shifted as depthToRangeImagePlanar does, so both use the same pixel
 *  convention). A point cloud has gaps between its points that widen as it comes closer to
 *  the camera, and through which farther points would show. Holes are filled by splatting
 *  the z-buffered points: each covers a disc of radius 0.75 spacing (just over spacing /
 *  sqrt 2, which closes a square grid of that spacing) at its depth; the nearest disc per
 *  pixel marks the visible surface, and the discs within a tolerance of it are blended, so
 *  points of the far side seen through the gaps are hidden. The silhouette grows by about
 *  the disc radius, gaps wider than the spacing (real holes in a scan) stay open, and
 *  surfaces seen at grazing angles come out somewhat nearer than they are (see the .cpp).
 *  Thread-safe: render() is const and keeps its buffers local. The model must outlive
 *  the renderer. */
class CloudRenderer final : public ObjectRenderer {
public:
  /** \throws hocp::Error if the model fails validate() or the intrinsics are unusable. */
  CloudRenderer(const PointCloudModel& model, const Intrinsics& K, double near_plane = 0.05);
  const Intrinsics& intrinsics() const override { return K_; }
  void render(const Pose& pose, DepthImage& depth, LabelImage* labels = nullptr) const override;

  /** Disc radius of a point, in units of the model's spacing. */
  static constexpr double kSplatRadius = 0.75;

private:
  const PointCloudModel* model_;
  Intrinsics K_;
  double near_;
};

} // namespace hocp
