#pragma once
// An object given as points (a scan), its spacing, and loading one: the model that
// CloudRenderer renders and a forest trained from a cloud keeps.
#include <hocp/render/mesh.h>

#include <Eigen/Geometry>

#include <cstddef>
#include <string>
#include <vector>

namespace hocp {

/** \brief An object given as points (model frame, metres), e.g. a scan. */
struct PointCloudModel {
  std::vector<Eigen::Vector3f> points; ///< finite points only
  /** Typical distance between neighbouring points (median nearest-neighbour distance),
   *  metres: sets how far each point is splatted when rendered. */
  double spacing = 0;
  std::string name; ///< e.g. the file's stem

  /** Fewer points than this cannot stand for a surface (validate() refuses them). */
  static constexpr std::size_t kMinPoints = 100;

  /** \brief No points. */
  bool empty() const { return points.empty(); }
  /** \brief Axis-aligned bounding box of the points. */
  Eigen::AlignedBox3f bounds() const;
  /** \brief Largest distance between two points (as Mesh::diameter() on the points). */
  double diameter() const;
  /** \throws hocp::Error naming the model: fewer than kMinPoints points, a non-finite
   *  point, or a spacing that is not positive and finite. */
  void validate() const;
};

/** \brief Median distance of (at most 2000 evenly chosen) points to their nearest other,
 *  non-coincident point. 0 if there is none. */
double estimatePointSpacing(const std::vector<Eigen::Vector3f>& points);

/** \brief Keeps the finite points, scales them (0.001 for millimetres) and estimates the
 *  spacing. \throws hocp::Error naming `name` if fewer than kMinPoints finite points are
 *  left (an all-NaN cloud says so). */
PointCloudModel makePointCloudModel(const std::vector<Eigen::Vector3f>& points, const std::string& name,
                                    double scale = 1.0);

/** \brief Loads a .pcd or .ply point cloud with PCL (x, y, z; faces of a PLY are ignored).
 *  LengthUnit::Auto takes a bounding-box diagonal over 10 units as millimetres (as
 *  loadMesh does). \throws hocp::Error for a missing or unreadable file, another
 *  extension, or too few finite points. */
PointCloudModel loadPointCloudModel(const std::string& path, LengthUnit unit = LengthUnit::Auto);

} // namespace hocp
