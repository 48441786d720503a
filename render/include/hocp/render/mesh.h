#pragma once
// Triangle meshes: loading (PLY, OBJ, ... through PCL), units and simple solids.
#include <hocp/core/camera.h>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace pcl {
struct PolygonMesh;
}

namespace hocp {

/** \brief A triangle mesh in metres. */
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;  ///< metres
  std::vector<Eigen::Vector3i> triangles; ///< three indices into vertices each
  std::string name;                       ///< e.g. the file's stem

  /** \brief Axis-aligned bounding box of the vertices. */
  Eigen::AlignedBox3f bounds() const;
  /** \brief Largest distance between two finite vertices (metres; 0 for none). Exact up
   *  to about 4000 vertices; larger meshes use an even subsample of 4000 plus the
   *  vertices extreme along x, y and z, which can only underestimate slightly. */
  double diameter() const;
  /** \brief Applies T to every vertex. */
  void transform(const Eigen::Affine3f& T);
  /** \brief Adds the vertices and triangles of `other` (indices shifted). */
  void append(const Mesh& other);
};

/** \brief How to interpret the lengths stored in a mesh file. */
enum class LengthUnit {
  Metres,
  Millimetres,
  /** Millimetres if the bounding-box diagonal exceeds 10 (units), metres otherwise. */
  Auto
};

/** \brief Loads a mesh with PCL (any format pcl::io::loadPolygonFile reads: PLY, OBJ,
 *  VTK, STL), triangulating polygons by fans and converting to metres. Faces of zero
 *  area (repeated or collinear vertices) are dropped; vertices no face uses are kept as
 *  they are.
 *  \throws hocp::Error if the file is missing, unreadable, has no face of non-zero area,
 *  or a face uses a non-finite vertex (the message names the file and the vertex). */
Mesh loadMesh(const std::string& path, LengthUnit unit = LengthUnit::Auto);

/** \brief Converts a PCL mesh; scale multiplies every coordinate (0.001 for mm files). */
Mesh meshFromPolygonMesh(const pcl::PolygonMesh& pm, double scale, const std::string& name);

/** \brief Refuses a model (mesh or point cloud) whose size says it is in the wrong unit:
 *  under 5 mm across is a file in metres read as millimetres, over 5 m is millimetres read
 *  as metres. No depth sensor registers either, and training on one would run long before
 *  failing for another reason. The message names `what`, its size and the likely unit, and
 *  ends with `fix_small` or `fix_large` (how the caller's user gives the unit).
 *  \throws hocp::Error */
void checkModelSize(double diameter_m, const std::string& what, const std::string& fix_small,
                    const std::string& fix_large);

/** \brief Number of triangles whose vertices are finite and not collinear. */
std::size_t countValidTriangles(const Mesh& mesh);

// Simple closed solids, centred at the origin (metres). Used by tests, the demo and the
// benchmark's distractors.
/** \brief A box with side lengths `size` along x, y, z. */
Mesh makeBox(const Eigen::Vector3f& size);
/** \brief A latitude-longitude sphere. */
Mesh makeUVSphere(float radius, int stacks = 32, int slices = 64);
/** \brief A closed cylinder along z (at least 3 slices). */
Mesh makeCylinder(float radius, float height, int slices = 48);
/** \brief A rectangle in the z = 0 plane, normal +z. */
Mesh makePlane(float size_x, float size_y);

} // namespace hocp
