#include <hocp/render/mesh.h>

#include <pcl/PolygonMesh.h>
#include <pcl/conversions.h>
#include <pcl/io/vtk_lib_io.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

namespace hocp {

Eigen::AlignedBox3f Mesh::bounds() const
{
  Eigen::AlignedBox3f box;
  for (const auto& v : vertices)
    if (v.allFinite())
      box.extend(v);
  return box;
}

double Mesh::diameter() const
{
  // Candidate set: a uniform subsample plus the vertices extreme along the box axes.
  std::vector<Eigen::Vector3f> pts;
  const std::size_t n = vertices.size();
  if (n == 0)
    return 0.0;
  const std::size_t step = std::max<std::size_t>(1, n / 4000);
  for (std::size_t i = 0; i < n; i += step)
    if (vertices[i].allFinite())
      pts.push_back(vertices[i]);
  // Extremes over the finite vertices only (a NaN compares false and would stick).
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::Vector3f *lo = nullptr, *hi = nullptr;
    for (const auto& v : vertices)
      if (v.allFinite()) {
        if (!lo || v[axis] < (*lo)[axis])
          lo = &v;
        if (!hi || v[axis] > (*hi)[axis])
          hi = &v;
      }
    if (lo) {
      pts.push_back(*lo);
      pts.push_back(*hi);
    }
  }
  double best = 0;
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (std::size_t j = i + 1; j < pts.size(); ++j)
      best = std::max(best, double((pts[i] - pts[j]).squaredNorm()));
  return std::sqrt(best);
}

void Mesh::transform(const Eigen::Affine3f& T)
{
  for (auto& v : vertices)
    v = T * v;
}

void Mesh::append(const Mesh& other)
{
  const int offset = int(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const auto& t : other.triangles)
    triangles.emplace_back(t + Eigen::Vector3i::Constant(offset));
}

Mesh meshFromPolygonMesh(const pcl::PolygonMesh& pm, double scale, const std::string& name)
{
  pcl::PointCloud<pcl::PointXYZ> cloud;
  pcl::fromPCLPointCloud2(pm.cloud, cloud);
  Mesh mesh;
  mesh.name = name;
  mesh.vertices.reserve(cloud.size());
  for (const auto& p : cloud.points)
    mesh.vertices.emplace_back(float(p.x * scale), float(p.y * scale), float(p.z * scale));
  const int nv = int(mesh.vertices.size());
  for (const auto& poly : pm.polygons) {
    const auto& idx = poly.vertices;
    bool ok = idx.size() >= 3;
    for (auto i : idx)
      ok = ok && int(i) < nv;
    if (!ok)
      continue;
    for (std::size_t k = 1; k + 1 < idx.size(); ++k) // fan triangulation
      mesh.triangles.emplace_back(int(idx[0]), int(idx[k]), int(idx[k + 1]));
  }
  return mesh;
}

std::size_t countValidTriangles(const Mesh& mesh)
{
  std::size_t n = 0;
  for (const auto& t : mesh.triangles) {
    const auto &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    if (a.allFinite() && b.allFinite() && c.allFinite() && (b - a).cross(c - a).norm() > 0)
      ++n;
  }
  return n;
}

void checkModelSize(double diameter_m, const std::string& what, const std::string& fix_small,
                    const std::string& fix_large)
{
  char mm[64];
  std::snprintf(mm, sizeof mm, "%.4g", diameter_m * 1e3);
  if (!(diameter_m >= 0.005)) // also NaN
    throw Error(what + " is " + mm + " mm across: it is probably in metres, read as millimetres (" + fix_small + ")");
  if (diameter_m > 5)
    throw Error(what + " is " + mm + " mm across: it is probably in millimetres, read as metres (" + fix_large + ")");
}

Mesh loadMesh(const std::string& path, LengthUnit unit)
{
  if (!std::ifstream(path).good())
    throw Error("cannot open mesh file '" + path + "'");
  pcl::PolygonMesh pm;
  // loadPolygonFile prints its own VTK errors; we add the file name and reason.
  if (pcl::io::loadPolygonFile(path, pm) == 0 && pm.cloud.data.empty())
    throw Error("mesh file '" + path + "' could not be read (unknown format or damaged)");
  Mesh mesh = meshFromPolygonMesh(pm, 1.0, path);
  if (mesh.vertices.empty())
    throw Error("mesh file '" + path + "' has no vertices");
  // A face on a non-finite vertex is damage (it would poison bounds, diameter and every
  // render): refused. A zero-area face draws nothing and gives no normal: dropped.
  std::vector<Eigen::Vector3i> kept;
  kept.reserve(mesh.triangles.size());
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3f& v = mesh.vertices[std::size_t(t[k])];
      if (!v.allFinite()) {
        char xyz[96];
        std::snprintf(xyz, sizeof xyz, "(%g, %g, %g)", v.x(), v.y(), v.z());
        throw Error("mesh file '" + path + "': vertex " + std::to_string(t[k]) + " " + xyz +
                    " is not finite but face " + std::to_string(f) + " uses it");
      }
    }
    const auto &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    if ((b - a).cross(c - a).norm() > 0)
      kept.push_back(t);
  }
  const std::size_t n_faces = mesh.triangles.size();
  mesh.triangles.swap(kept);
  if (mesh.triangles.empty())
    throw Error("mesh file '" + path + "' has no usable triangles (" + std::to_string(n_faces) +
                " faces, none with a non-zero area); a point cloud is not a mesh");
  double scale = 1.0;
  if (unit == LengthUnit::Millimetres)
    scale = 1e-3;
  else if (unit == LengthUnit::Auto) {
    const double diag = mesh.bounds().diagonal().norm();
    scale = diag > 10.0 ? 1e-3 : 1.0; // nothing we register is 10 m across
  }
  if (scale != 1.0)
    for (auto& v : mesh.vertices)
      v *= float(scale);
  return mesh;
}

namespace {
void addQuad(Mesh& m, int a, int b, int c, int d)
{
  m.triangles.emplace_back(a, b, c);
  m.triangles.emplace_back(a, c, d);
}
} // namespace

Mesh makeBox(const Eigen::Vector3f& size)
{
  Mesh m;
  m.name = "box";
  const Eigen::Vector3f h = size / 2;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z());
  // Outward-facing quads (counter-clockwise seen from outside).
  addQuad(m, 0, 2, 3, 1); // -z
  addQuad(m, 4, 5, 7, 6); // +z
  addQuad(m, 0, 1, 5, 4); // -y
  addQuad(m, 2, 6, 7, 3); // +y
  addQuad(m, 0, 4, 6, 2); // -x
  addQuad(m, 1, 3, 7, 5); // +x
  return m;
}

Mesh makeUVSphere(float radius, int stacks, int slices)
{
  Mesh m;
  m.name = "sphere";
  stacks = std::max(stacks, 3);
  slices = std::max(slices, 3);
  for (int i = 0; i <= stacks; ++i) {
    const double th = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      m.vertices.emplace_back(float(radius * std::sin(th) * std::cos(ph)), float(radius * std::sin(th) * std::sin(ph)),
                              float(radius * std::cos(th)));
    }
  }
  auto id = [slices](int i, int j) { return i * slices + (j % slices); };
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j)
      addQuad(m, id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
  return m;
}

Mesh makeCylinder(float radius, float height, int slices)
{
  Mesh m;
  m.name = "cylinder";
  slices = std::max(slices, 3);
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      m.vertices.emplace_back(float(radius * std::cos(ph)), float(radius * std::sin(ph)), k ? height / 2 : -height / 2);
    }
  const int bottom = int(m.vertices.size());
  m.vertices.emplace_back(0.f, 0.f, -height / 2);
  m.vertices.emplace_back(0.f, 0.f, height / 2);
  for (int j = 0; j < slices; ++j) {
    const int j1 = (j + 1) % slices;
    addQuad(m, j, j1, slices + j1, slices + j);
    m.triangles.emplace_back(bottom, j1, j);
    m.triangles.emplace_back(bottom + 1, slices + j, slices + j1);
  }
  return m;
}

Mesh makePlane(float size_x, float size_y)
{
  Mesh m;
  m.name = "plane";
  m.vertices = {{-size_x / 2, -size_y / 2, 0},
                {size_x / 2, -size_y / 2, 0},
                {size_x / 2, size_y / 2, 0},
                {-size_x / 2, size_y / 2, 0}};
  addQuad(m, 0, 1, 2, 3);
  return m;
}

} // namespace hocp
