#include <hocp/core/camera.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

namespace hocp {

Intrinsics Intrinsics::linemod()
{
  Intrinsics K;
  K.fx = 572.4114;
  K.fy = 573.57043;
  K.cx = 325.2611;
  K.cy = 242.04899;
  K.width = 640;
  K.height = 480;
  return K;
}

namespace {
constexpr double kMaxPrincipalPoint = 65536;
}

void Intrinsics::validate() const
{
  auto bad = [](const std::string& what) { throw Error("invalid intrinsics: " + what); };
  if (!(std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy)))
    bad("fx, fy, cx, cy must be finite");
  if (fx <= 0 || fy <= 0)
    bad("focal lengths must be positive (fx " + std::to_string(fx) + ", fy " + std::to_string(fy) + ")");
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
    bad("image size " + std::to_string(width) + "x" + std::to_string(height) + " is outside 1..16384");
  if (fx > 100.0 * width || fy > 100.0 * height || fx < 0.01 * width || fy < 0.01 * height)
    bad("focal length " + std::to_string(fx) + " px is absurd for a " + std::to_string(width) + " px wide image");
  // A crop of an image keeps the image's principal point, which may then lie far outside the
  // crop: only a point beyond any sensor's image (4 x 16384 px) is absurd.
  if (std::abs(cx) > kMaxPrincipalPoint || std::abs(cy) > kMaxPrincipalPoint)
    bad("principal point (" + std::to_string(cx) + ", " + std::to_string(cy) + ") lies more than " +
        std::to_string(int(kMaxPrincipalPoint)) + " px from the image");
}

double medianValidDepth(const DepthImage& depth)
{
  std::vector<float> z;
  z.reserve(depth.data.size());
  for (float v : depth.data)
    if (std::isfinite(v) && v > 0)
      z.push_back(v);
  if (z.empty())
    return 0;
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  return z[z.size() / 2];
}

void checkDepthUnits(double median_depth_m, const std::string& what)
{
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", median_depth_m);
  if (median_depth_m > 20)
    throw Error(what + ": the median depth is " + buf +
                " m, more than 20 m away: the depth is probably millimetres given as metres "
                "(or its depth scale is 1000x too large)");
  if (median_depth_m > 0 && median_depth_m < 0.05)
    throw Error(what + ": the median depth is " + buf +
                " m, nearer than 5 cm: the depth is probably metres stored where millimetres were "
                "expected (or its depth scale is 1000x too small)");
}

Box Box::clipped(int w, int h) const
{
  const int x0 = std::max(x, 0), y0 = std::max(y, 0);
  // Compute the far corner in 64 bits: a huge box must not overflow.
  const long long x1 = std::min<long long>((long long)x + width, w);
  const long long y1 = std::min<long long>((long long)y + height, h);
  Box b;
  b.x = x0;
  b.y = y0;
  b.width = int(std::max<long long>(0, x1 - x0));
  b.height = int(std::max<long long>(0, y1 - y0));
  return b;
}

Intrinsics fitIntrinsics(const std::vector<Eigen::Vector3f>& pts, int width, int height)
{
  if (width <= 0 || height <= 0 || pts.size() != std::size_t(width) * std::size_t(height))
    throw Error("fitIntrinsics: " + std::to_string(pts.size()) + " points are not an organized " +
                std::to_string(width) + " x " + std::to_string(height) + " cloud");
  // u = fx (x / z) + cx for every valid point at column u: two 2-parameter line fits.
  Eigen::Matrix2d Ax = Eigen::Matrix2d::Zero(), Ay = Eigen::Matrix2d::Zero();
  Eigen::Vector2d bx = Eigen::Vector2d::Zero(), by = Eigen::Vector2d::Zero();
  std::size_t n = 0;
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      const Eigen::Vector3f& p = pts[std::size_t(v) * width + u];
      if (!p.allFinite() || !(p.z() > 0))
        continue;
      const double a = p.x() / p.z(), b = p.y() / p.z();
      Ax += Eigen::Vector2d(a, 1) * Eigen::RowVector2d(a, 1);
      bx += Eigen::Vector2d(a, 1) * u;
      Ay += Eigen::Vector2d(b, 1) * Eigen::RowVector2d(b, 1);
      by += Eigen::Vector2d(b, 1) * v;
      ++n;
    }
  if (n < 10 || std::abs(Ax.determinant()) < 1e-12 || std::abs(Ay.determinant()) < 1e-12)
    throw Error("cannot infer the intrinsics from the organized cloud: its " + std::to_string(n) +
                " valid points do not determine them (too few, or all on one row or column)");
  const Eigen::Vector2d sx = Ax.ldlt().solve(bx), sy = Ay.ldlt().solve(by);
  Intrinsics K;
  K.fx = sx[0];
  K.cx = sx[1];
  K.fy = sy[0];
  K.cy = sy[1];
  K.width = width;
  K.height = height;
  K.pixel_center = 0.0;
  K.validate();
  return K;
}

std::vector<Eigen::Vector3f> depthToPoints(const DepthImage& depth, const Intrinsics& K, Box box)
{
  if (box.empty())
    box = Box{0, 0, depth.width, depth.height};
  box = box.clipped(depth.width, depth.height);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<Eigen::Vector3f> pts(std::size_t(std::max(box.width, 0)) * std::max(box.height, 0),
                                   Eigen::Vector3f::Constant(nan));
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      const float z = depth(box.x + x, box.y + y);
      if (z > 0.f && std::isfinite(z))
        pts[std::size_t(y) * box.width + x] = K.backproject(box.x + x, box.y + y, z).cast<float>();
    }
  return pts;
}

Box projectedBox(const std::vector<Eigen::Vector3f>& points, const Pose& pose, const Intrinsics& K, double grow)
{
  constexpr double kNearest = 0.05; // metres in front of the camera's plane
  double u0 = std::numeric_limits<double>::infinity(), v0 = u0, u1 = -u0, v1 = -u0;
  for (const auto& p : points) {
    if (!p.allFinite())
      continue;
    const Eigen::Vector3d q = pose * p.cast<double>();
    if (!(q.z() > kNearest))
      return {};
    const Eigen::Vector2d uv = K.project(q);
    u0 = std::min(u0, uv.x() - K.pixel_center);
    u1 = std::max(u1, uv.x() - K.pixel_center);
    v0 = std::min(v0, uv.y() - K.pixel_center);
    v1 = std::max(v1, uv.y() - K.pixel_center);
  }
  if (!(u1 >= u0) || !(v1 >= v0) || !std::isfinite(u0 + u1 + v0 + v1) || !(grow >= 0))
    return {};
  const double gx = grow * (u1 - u0), gy = grow * (v1 - v0);
  // Beyond int's range the box means nothing: none rather than an overflow.
  if (std::max({std::abs(u0 - gx), std::abs(u1 + gx), std::abs(v0 - gy), std::abs(v1 + gy)}) > 1e8)
    return {};
  // The pixels the extremes fall in: pixel i spans [i - 0.5, i + 0.5) here.
  const int x0 = int(std::floor(u0 - gx + 0.5)), y0 = int(std::floor(v0 - gy + 0.5));
  const int x1 = int(std::floor(u1 + gx + 0.5)), y1 = int(std::floor(v1 + gy + 0.5));
  return Box{x0, y0, x1 - x0 + 1, y1 - y0 + 1};
}

DepthImage pointsToDepth(const std::vector<Eigen::Vector3f>& organized, int width, int height)
{
  if (width < 0 || height < 0 || organized.size() != std::size_t(width) * std::size_t(height))
    throw Error("pointsToDepth: " + std::to_string(organized.size()) + " points are not a " + std::to_string(width) +
                " x " + std::to_string(height) + " image");
  DepthImage depth(width, height, 0.f);
  for (std::size_t i = 0; i < organized.size(); ++i)
    if (organized[i].allFinite() && organized[i].z() > 0)
      depth.data[i] = organized[i].z();
  return depth;
}

} // namespace hocp
