#include <hocp/render/sensor_model.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace hocp {

namespace {

// Counter-based randomness: splitmix64 finaliser over (seed, stream, index).
inline std::uint64_t mix(std::uint64_t z)
{
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

inline std::uint64_t hash3(std::uint64_t seed, std::uint64_t stream, std::uint64_t index)
{
  return mix(mix(mix(seed) ^ (stream * 0xd1b54a32d192ed03ull)) ^ index);
}

/// Uniform in (0, 1).
inline double uniform(std::uint64_t seed, std::uint64_t stream, std::uint64_t index)
{
  return (double(hash3(seed, stream, index) >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

/// Standard normal (Box-Muller on two hashed uniforms).
inline double gaussian(std::uint64_t seed, std::uint64_t stream, std::uint64_t index)
{
  const double u1 = uniform(seed, stream, 2 * index), u2 = uniform(seed, stream, 2 * index + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

enum Stream : std::uint64_t { kGrazing = 1, kJitterX = 2, kJitterY = 3, kNoise = 4, kDropout = 5 };

void requirePositive(double v, const char* name)
{
  if (!(v > 0) || !std::isfinite(v))
    throw Error(std::string("KinectV1Options: ") + name + " must be positive and finite");
}

void requireNonNegative(double v, const char* name)
{
  if (!(v >= 0) || !std::isfinite(v))
    throw Error(std::string("KinectV1Options: ") + name + " must be >= 0 and finite");
}

} // namespace

KinectV1Options KinectV1Options::none()
{
  KinectV1Options o;
  o.projector_shadow = o.grazing_dropout = o.lateral_jitter = false;
  o.axial_noise = o.quantisation = o.range_limits = o.random_dropout = false;
  return o;
}

void KinectV1Options::validate() const
{
  requireNonNegative(baseline, "baseline");
  requireNonNegative(shadow_tolerance_px, "shadow_tolerance_px");
  if (!(grazing_start_deg >= 0 && grazing_start_deg < grazing_full_deg && grazing_full_deg <= 90))
    throw Error("KinectV1Options: need 0 <= grazing_start_deg < grazing_full_deg <= 90");
  if (normal_step_px < 1)
    throw Error("KinectV1Options: normal_step_px must be >= 1");
  requireNonNegative(lateral_sigma_px, "lateral_sigma_px");
  requirePositive(edge_jump, "edge_jump");
  requireNonNegative(noise_sigma0, "noise_sigma0");
  requireNonNegative(noise_sigma2, "noise_sigma2");
  requirePositive(quantisation_coefficient, "quantisation_coefficient");
  if (!(min_depth >= 0 && min_depth < max_depth))
    throw Error("KinectV1Options: need 0 <= min_depth < max_depth");
  if (!(dropout_probability >= 0 && dropout_probability <= 1))
    throw Error("KinectV1Options: dropout_probability must be in [0, 1]");
}

double quantiseKinectDepth(double z, double c)
{
  if (!(z > 0))
    return z;
  const double units = std::max(1.0, std::round(1.0 / (c * z)));
  return 1.0 / (c * units);
}

double kinectAxialSigma(double z, const KinectV1Options& o)
{
  const double d = z - o.noise_z0;
  return o.noise_sigma0 + o.noise_sigma2 * d * d;
}

Image<std::uint8_t> projectorShadowMask(const DepthImage& depth, const Intrinsics& K, double baseline,
                                        double tolerance_px)
{
  Image<std::uint8_t> mask(depth.width, depth.height, 0);
  if (!(baseline > 0))
    return mask;
  const double fb = K.fx * baseline; // disparity (px) = fb / z
  const double lowest = -std::numeric_limits<double>::infinity();
  for (int y = 0; y < depth.height; ++y) {
    double best = lowest; // max over u' > u of d(u') - u'
    for (int x = depth.width - 1; x >= 0; --x) {
      const float z = depth(x, y);
      if (!(z > 0))
        continue;
      const double key = fb / z - x;
      if (best > key + tolerance_px)
        mask(x, y) = 1;
      best = std::max(best, key);
    }
  }
  return mask;
}

Image<float> viewingAngleDeg(const DepthImage& depth, const Intrinsics& K, double edge_jump, int step_px)
{
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Image<float> angle(depth.width, depth.height, nan);
  const int W = depth.width, H = depth.height;
  auto ok = [&](int x, int y, float z) {
    if (!depth.inside(x, y))
      return false;
    const float zn = depth(x, y);
    return zn > 0 && std::abs(zn - z) <= edge_jump * z * step_px;
  };
  const int st = std::max(1, step_px);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float z = depth(x, y);
      if (!(z > 0))
        continue;
      const Eigen::Vector3d p = K.backproject(x, y, z);
      // One-sided differences towards the neighbour with the smaller depth jump.
      auto tangent = [&](int dx, int dy, Eigen::Vector3d& t) {
        const bool a = ok(x + dx, y + dy, z), b = ok(x - dx, y - dy, z);
        if (!a && !b) {
          // Both neighbours jump: a steep but continuous surface if depth runs
          // monotonically through the pixel (then the central difference), else a spike.
          if (!depth.inside(x + dx, y + dy) || !depth.inside(x - dx, y - dy))
            return false;
          const float zp = depth(x + dx, y + dy), zm = depth(x - dx, y - dy);
          if (!(zp > 0) || !(zm > 0) || !((zp - z) * (z - zm) > 0))
            return false;
          const double ratio = std::abs(zp - z) / std::abs(z - zm);
          if (ratio > 3 || ratio < 1.0 / 3)
            return false; // an edge next to a slope, not one slope
          t = 0.5 * (K.backproject(x + dx, y + dy, zp) - K.backproject(x - dx, y - dy, zm));
          return true;
        }
        int s = 1;
        if (a && b)
          s = std::abs(depth(x + dx, y + dy) - z) <= std::abs(depth(x - dx, y - dy) - z) ? 1 : -1;
        else if (!a)
          s = -1;
        const int xn = x + s * dx, yn = y + s * dy;
        t = (K.backproject(xn, yn, depth(xn, yn)) - p) * double(s);
        return true;
      };
      Eigen::Vector3d tx, ty;
      if (!tangent(st, 0, tx) || !tangent(0, st, ty))
        continue;
      const Eigen::Vector3d n = tx.cross(ty);
      const double nn = n.norm(), pn = p.norm();
      if (!(nn > 0) || !(pn > 0))
        continue;
      const double c = std::min(1.0, std::abs(n.dot(p)) / (nn * pn));
      angle(x, y) = float(std::acos(c) * 180.0 / M_PI);
    }
  return angle;
}

DepthImage applyKinectV1(const DepthImage& clean, const Intrinsics& K, const KinectV1Options& o)
{
  o.validate();
  if (clean.width != K.width || clean.height != K.height ||
      clean.data.size() != std::size_t(clean.width) * clean.height)
    throw Error("applyKinectV1: depth image is " + std::to_string(clean.width) + "x" + std::to_string(clean.height) +
                ", intrinsics are " + std::to_string(K.width) + "x" + std::to_string(K.height));
  const int W = clean.width, H = clean.height;
  const std::uint64_t seed = o.seed;
  DepthImage out = clean;

  // 1 + 2: pixels the sensor cannot measure, decided on the clean geometry.
  Image<std::uint8_t> invalid(W, H, 0);
  if (o.projector_shadow) {
    const auto shadow = projectorShadowMask(clean, K, o.baseline, o.shadow_tolerance_px);
    for (std::size_t i = 0; i < invalid.data.size(); ++i)
      invalid.data[i] |= shadow.data[i];
  }
  if (o.grazing_dropout) {
    const auto angle = viewingAngleDeg(clean, K, o.edge_jump, o.normal_step_px);
    const double span = o.grazing_full_deg - o.grazing_start_deg;
    for (std::size_t i = 0; i < angle.data.size(); ++i) {
      const float a = angle.data[i];
      if (!(a > o.grazing_start_deg))
        continue;
      const double p = std::min(1.0, (a - o.grazing_start_deg) / span);
      if (uniform(seed, kGrazing, i) < p)
        invalid.data[i] = 1;
    }
  }

  // 3: lateral jitter. Pixels next to a depth discontinuity (or to a pixel without depth)
  // take the clean depth of a pixel shifted by a rounded Gaussian offset.
  if (o.lateral_jitter && o.lateral_sigma_px > 0) {
    auto isEdge = [&](int x, int y) {
      const float z = clean(x, y);
      static const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        const int xn = x + dx[k], yn = y + dy[k];
        if (!clean.inside(xn, yn))
          continue;
        const float zn = clean(xn, yn);
        if ((z > 0) != (zn > 0))
          return true;
        if (z > 0 && std::abs(zn - z) > o.edge_jump * std::max(z, zn))
          return true;
      }
      return false;
    };
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        if (!isEdge(x, y))
          continue;
        const std::size_t i = std::size_t(y) * W + x;
        const int sx = int(std::lround(o.lateral_sigma_px * gaussian(seed, kJitterX, i)));
        const int sy = int(std::lround(o.lateral_sigma_px * gaussian(seed, kJitterY, i)));
        const int xs = std::clamp(x + sx, 0, W - 1), ys = std::clamp(y + sy, 0, H - 1);
        out(x, y) = clean(xs, ys);
      }
  }

  // 4 + 5 + 6 + 7 per pixel.
  for (std::size_t i = 0; i < out.data.size(); ++i) {
    float& z = out.data[i];
    if (!(z > 0) || invalid.data[i]) {
      z = 0.f;
      continue;
    }
    double zd = z;
    if (o.axial_noise)
      zd += kinectAxialSigma(zd, o) * gaussian(seed, kNoise, i);
    if (o.quantisation)
      zd = quantiseKinectDepth(zd, o.quantisation_coefficient);
    if (o.range_limits && (zd < o.min_depth || zd > o.max_depth))
      zd = 0;
    if (o.random_dropout && o.dropout_probability > 0 && uniform(seed, kDropout, i) < o.dropout_probability)
      zd = 0;
    z = zd > 0 ? float(zd) : 0.f;
  }
  return out;
}

} // namespace hocp
