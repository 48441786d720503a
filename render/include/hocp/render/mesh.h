#pragma once
// Triangle meshes: loading (PLY, OBJ, ... through PCL), units and simple solids.
#include <hocp/render/camera.h>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace pcl {
struct PolygonMesh;
}

namespace hocp {

/** \brief A triangle mesh in metres. */
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::string name;

  Eigen::AlignedBox3f bounds() const;
  /** \brief Largest distance between two vertices (exact, O(n^2) over the convex-hull-free
   *  vertex set is avoided: computed on at most 4000 evenly chosen vertices plus the
   *  bounding-box extreme vertices). */
  double diameter() const;
  void transform(const Eigen::Affine3f& T);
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
 *  VTK, STL), triangulating polygons by fans and converting to metres.
 *  \throws hocp::Error if the file is missing, unreadable or has no usable faces. */
Mesh loadMesh(const std::string& path, LengthUnit unit = LengthUnit::Auto);

/** \brief Converts a PCL mesh; scale multiplies every coordinate (0.001 for mm files). */
Mesh meshFromPolygonMesh(const pcl::PolygonMesh& pm, double scale, const std::string& name);

/** \brief Number of triangles whose vertices are finite and not collinear. */
std::size_t countValidTriangles(const Mesh& mesh);

// Simple closed solids, centred at the origin (metres). Used by tests, the demo and the
// benchmark's distractors.
Mesh makeBox(const Eigen::Vector3f& size);
Mesh makeUVSphere(float radius, int stacks = 32, int slices = 64);
Mesh makeCylinder(float radius, float height, int slices = 48);
/** \brief A rectangle in the z = 0 plane, normal +z. */
Mesh makePlane(float size_x, float size_y);

} // namespace hocp
