#pragma once
// An object's surface as the refinement and the score see it: area-uniform samples with
// outward normals (doc/refine.md).
#include <hocp/render/mesh.h>

#include <Eigen/Core>

#include <vector>

namespace hocp {

/** \brief Surface samples of an object in its model frame (metres) with outward unit
 *  normals. */
struct SurfaceSamples {
  std::vector<Eigen::Vector3f> points;  ///< model frame, metres
  std::vector<Eigen::Vector3f> normals; ///< outward, unit length, one per point
};

/** \brief `count` area-uniform samples of the mesh's triangles (seeded, the same on every
 *  platform) with the triangle normals. \throws hocp::Error for a mesh without faces or
 *  with zero area. */
SurfaceSamples sampleSurface(const Mesh& mesh, int count, unsigned seed = 1);

} // namespace hocp
