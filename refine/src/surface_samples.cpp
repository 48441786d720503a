#include <hocp/refine/surface_samples.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace hocp {

SurfaceSamples sampleSurface(const Mesh& mesh, int count, unsigned seed)
{
  if (mesh.triangles.empty())
    throw Error("sampleSurface: the mesh '" + mesh.name + "' has no faces");
  // Area-weighted triangle choice, uniform barycentric sample.
  std::vector<double> cum;
  cum.reserve(mesh.triangles.size());
  std::vector<Eigen::Vector3f> normals;
  normals.reserve(mesh.triangles.size());
  double total = 0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3f a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    const Eigen::Vector3f n = (b - a).cross(c - a);
    const double area = 0.5 * double(n.norm());
    total += std::isfinite(area) ? area : 0.0;
    cum.push_back(total);
    normals.push_back(n.norm() > 0 ? Eigen::Vector3f(n.normalized()) : Eigen::Vector3f::Zero());
  }
  if (!(total > 0))
    throw Error("sampleSurface: the mesh '" + mesh.name + "' has zero area");
  std::mt19937 rng(seed);
  auto uni = [&] { return double(rng() >> 5) * (1.0 / 134217728.0); }; // [0, 1), portable
  SurfaceSamples s;
  s.points.reserve(std::size_t(std::max(0, count)));
  s.normals.reserve(std::size_t(std::max(0, count)));
  while (int(s.points.size()) < count) {
    const double r = uni() * total;
    const std::size_t k =
        std::min<std::size_t>(std::lower_bound(cum.begin(), cum.end(), r) - cum.begin(), cum.size() - 1);
    if (normals[k].isZero())
      continue;
    const auto& t = mesh.triangles[k];
    double u = uni(), v = uni();
    if (u + v > 1) {
      u = 1 - u;
      v = 1 - v;
    }
    const Eigen::Vector3f a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    s.points.push_back(a + float(u) * (b - a) + float(v) * (c - a));
    s.normals.push_back(normals[k]);
  }
  return s;
}

} // namespace hocp
