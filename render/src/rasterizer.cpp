#include <hocp/render/rasterizer.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace hocp {

namespace {

// Double precision: a clipped table plane projects to coordinates of 1e5 px and more,
// where float edge functions would crack shared edges.
struct ScreenVertex {
  double u, v;  // continuous image coordinates
  double inv_z; // 1 / depth: affine in screen space, so interpolating it is exact
};

// Edge function: twice the signed area of (a, b, p).
inline double edge(double ax, double ay, double bx, double by, double px, double py)
{
  return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
}

// Top-left fill rule (for either winding), so that pixels on an edge shared by two
// triangles are drawn exactly once.
inline bool isTopLeft(double ax, double ay, double bx, double by, bool ccw)
{
  const double dx = ccw ? bx - ax : ax - bx;
  const double dy = ccw ? by - ay : ay - by;
  return (dy < 0) || (dy == 0 && dx > 0);
}

// Clips a camera-frame triangle against z >= near. Returns 0, 3 or 4 vertices (a polygon).
int clipNear(const std::array<Eigen::Vector3f, 3>& in, float near, std::array<Eigen::Vector3f, 4>& out)
{
  int n = 0;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3f& a = in[k];
    const Eigen::Vector3f& b = in[(k + 1) % 3];
    const bool ain = a.z() >= near, bin = b.z() >= near;
    if (ain)
      out[n++] = a;
    if (ain != bin) {
      const float t = (near - a.z()) / (b.z() - a.z());
      out[n++] = a + t * (b - a);
    }
  }
  return n;
}

} // namespace

DepthRenderer::DepthRenderer(const Intrinsics& K, double near_plane) : K_(K), near_(near_plane)
{
  K_.validate();
  if (!(near_plane > 0))
    throw Error("DepthRenderer: near plane must be positive");
}

DepthImage DepthRenderer::render(const Mesh& mesh, const Pose& pose) const
{
  DepthImage depth;
  render({RenderItem{&mesh, pose, 1}}, depth, nullptr);
  return depth;
}

void DepthRenderer::render(const std::vector<RenderItem>& items, DepthImage& depth, LabelImage* labels) const
{
  renderBox(items, Box{0, 0, K_.width, K_.height}, depth, labels);
}

void DepthRenderer::renderBox(const std::vector<RenderItem>& items, const Box& box_in, DepthImage& depth,
                              LabelImage* labels) const
{
  Box box = box_in.clipped(K_.width, K_.height);
  if (box.empty())
    box = Box{0, 0, 0, 0};
  const float inf = std::numeric_limits<float>::infinity();
  if (depth.width != box.width || depth.height != box.height)
    depth = DepthImage(box.width, box.height, inf);
  else
    std::fill(depth.data.begin(), depth.data.end(), inf);
  if (labels) {
    if (labels->width != box.width || labels->height != box.height)
      *labels = LabelImage(box.width, box.height, 0);
    else
      std::fill(labels->data.begin(), labels->data.end(), 0);
  }
  if (!box.empty())
    for (const auto& item : items)
      if (item.mesh)
        rasterize(item, box, depth, labels);
  for (auto& z : depth.data)
    if (z == inf)
      z = 0.f;
}

void DepthRenderer::rasterize(const RenderItem& item, const Box& viewport, DepthImage& depth, LabelImage* labels) const
{
  const Mesh& mesh = *item.mesh;
  const Eigen::Matrix3f R = item.pose.linear().cast<float>();
  const Eigen::Vector3f t = item.pose.translation().cast<float>();
  // Camera-frame vertices, and their projections when in front of the near plane.
  thread_local std::vector<Eigen::Vector3f> cam;
  thread_local std::vector<ScreenVertex> scr;
  cam.resize(mesh.vertices.size());
  scr.resize(mesh.vertices.size());
  const double fx = K_.fx, fy = K_.fy, cx = K_.cx, cy = K_.cy;
  const float near = float(near_);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f p = R * mesh.vertices[i] + t;
    cam[i] = p;
    if (p.z() >= near)
      scr[i] = {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy, 1.0 / p.z()};
  }
  const double pc = K_.pixel_center;
  // Pixels (i, j) of the image, drawn into the viewport's buffer at (i - x0, j - y0).
  const int x0 = viewport.x, y0 = viewport.y, W = viewport.width;
  const int i_last = viewport.x + viewport.width - 1, j_last = viewport.y + viewport.height - 1;
  float* zbuf = depth.data.data();
  std::uint16_t* lbuf = labels ? labels->data.data() : nullptr;
  const std::uint16_t label = item.label;

  auto drawTriangle = [&](const ScreenVertex& a, const ScreenVertex& b, const ScreenVertex& c) {
    const double area = edge(a.u, a.v, b.u, b.v, c.u, c.v);
    if (!(std::abs(area) > 1e-12))
      return; // degenerate or NaN
    const bool ccw = area > 0;
    // Pixels whose sample point (i + pc, j + pc) may lie inside the triangle.
    const double umin = std::min({a.u, b.u, c.u}), umax = std::max({a.u, b.u, c.u});
    const double vmin = std::min({a.v, b.v, c.v}), vmax = std::max({a.v, b.v, c.v});
    // Clamped in double first: a vertex far off screen would overflow int.
    const int i0 = int(std::max(double(x0), std::ceil(umin - pc)));
    const int i1 = int(std::min(double(i_last), std::floor(umax - pc)));
    const int j0 = int(std::max(double(y0), std::ceil(vmin - pc)));
    const int j1 = int(std::min(double(j_last), std::floor(vmax - pc)));
    if (i0 > i1 || j0 > j1)
      return;
    const double inv_area = 1.0 / area;
    const bool tl0 = isTopLeft(b.u, b.v, c.u, c.v, ccw);
    const bool tl1 = isTopLeft(c.u, c.v, a.u, a.v, ccw);
    const bool tl2 = isTopLeft(a.u, a.v, b.u, b.v, ccw);
    for (int j = j0; j <= j1; ++j) {
      const double py = j + pc;
      for (int i = i0; i <= i1; ++i) {
        const double px = i + pc;
        const double w0 = edge(b.u, b.v, c.u, c.v, px, py) * inv_area;
        const double w1 = edge(c.u, c.v, a.u, a.v, px, py) * inv_area;
        const double w2 = edge(a.u, a.v, b.u, b.v, px, py) * inv_area;
        // Inside test (weights are normalised, so the sign is winding-independent).
        if (w0 < 0 || w1 < 0 || w2 < 0)
          continue;
        if ((w0 == 0 && !tl0) || (w1 == 0 && !tl1) || (w2 == 0 && !tl2))
          continue;
        const float z = float(1.0 / (w0 * a.inv_z + w1 * b.inv_z + w2 * c.inv_z));
        const std::size_t at = std::size_t(j - y0) * W + std::size_t(i - x0);
        float& zb = zbuf[at];
        if (z < zb) {
          zb = z;
          if (lbuf)
            lbuf[at] = label;
        }
      }
    }
  };

  for (const auto& tri : mesh.triangles) {
    const int ia = tri[0], ib = tri[1], ic = tri[2];
    const bool in_a = cam[ia].z() >= near, in_b = cam[ib].z() >= near, in_c = cam[ic].z() >= near;
    if (in_a && in_b && in_c) {
      drawTriangle(scr[ia], scr[ib], scr[ic]);
      continue;
    }
    if (!in_a && !in_b && !in_c)
      continue;
    std::array<Eigen::Vector3f, 4> poly;
    const int n = clipNear({cam[ia], cam[ib], cam[ic]}, near, poly);
    std::array<ScreenVertex, 4> sv;
    for (int k = 0; k < n; ++k) {
      const auto& p = poly[k];
      sv[k] = {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy, 1.0 / p.z()};
    }
    for (int k = 1; k + 1 < n; ++k)
      drawTriangle(sv[0], sv[k], sv[k + 1]);
  }
}

Box labelBox(const LabelImage& labels, std::uint16_t label)
{
  int x0 = labels.width, y0 = labels.height, x1 = -1, y1 = -1;
  for (int y = 0; y < labels.height; ++y)
    for (int x = 0; x < labels.width; ++x) {
      const auto l = labels(x, y);
      if (label == 0 ? l != 0 : l == label) {
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
        y0 = std::min(y0, y);
        y1 = std::max(y1, y);
      }
    }
  if (x1 < 0)
    return Box{};
  return Box{x0, y0, x1 - x0 + 1, y1 - y0 + 1};
}

} // namespace hocp
