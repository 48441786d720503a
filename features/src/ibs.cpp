// Normalisation, active lattice, evaluation, normals and zero set of the IBS core.
#include <hocp/features/ibs.h>

#include "ibs_internal.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

namespace hocp {

void NormalizationOptions::validate() const
{
  if (N < 2 || N > 1000)
    throw Error("HoCP normalisation: N = " + std::to_string(N) + " is out of range [2, 1000]");
  if (!(scale > 0) || !std::isfinite(scale))
    throw Error("HoCP normalisation: scale s = " + std::to_string(scale) + " must be > 0");
  if (depth_gate && (!(phi > 0) || !std::isfinite(phi)))
    throw Error("HoCP normalisation: the depth gate is on but the model diameter phi = " + std::to_string(phi) +
                " is not > 0 (set phi or turn the gate off)");
}

void normalize(const PointsView& P, const NormalizationOptions& opt, NormalizedCloud& out)
{
  opt.validate();
  out.u.clear();
  out.source.clear();
  out.n_valid = out.n_gated = out.n_dropped = 0;
  out.depth_median = 0;
  out.extent.setZero();
  const bool organized = P.organized();
  out.width = organized ? P.width : 0;
  out.height = organized ? P.height : 0;
  out.kept_of_input.assign(organized ? P.count : 0, -1);

  // Depth median of the valid points (only needed by the gate).
  out.scratch_.clear();
  for (std::size_t i = 0; i < P.count; ++i)
    if (P.valid(i)) {
      ++out.n_valid;
      if (opt.depth_gate)
        out.scratch_.push_back(P.data[i * P.stride + 2]);
    }
  if (out.n_valid == 0)
    throw Error("HoCP normalisation: the crop has no valid point (empty or all NaN / zero depth)");
  double med = 0;
  if (opt.depth_gate) {
    auto mid = out.scratch_.begin() + out.scratch_.size() / 2;
    std::nth_element(out.scratch_.begin(), mid, out.scratch_.end());
    med = *mid;
    out.depth_median = med;
  }
  auto kept_by_gate = [&](std::size_t i) {
    return P.valid(i) && detail::keptByDepthGate(double(P.data[i * P.stride + 2]), opt, med);
  };

  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  std::size_t n = 0;
  for (std::size_t i = 0; i < P.count; ++i) {
    if (!P.valid(i))
      continue;
    if (!kept_by_gate(i)) {
      ++out.n_gated;
      continue;
    }
    const Eigen::Vector3d X = P[i].cast<double>();
    sum += X;
    lo = lo.cwiseMin(X);
    hi = hi.cwiseMax(X);
    ++n;
  }
  if (n == 0)
    throw Error("HoCP normalisation: no point is left after the depth gate");
  const double alpha = (hi - lo).maxCoeff();
  if (!(alpha > 0))
    throw Error("HoCP normalisation: degenerate crop (all " + std::to_string(n) + " points coincide; zero extent)");
  Normalization& nm = out.norm;
  nm.N = opt.N;
  nm.scale = opt.scale;
  nm.alpha = alpha;
  nm.centre = opt.centre == CentreMode::Mean ? Eigen::Vector3d(sum / double(n)) : Eigen::Vector3d(0.5 * (lo + hi));

  const double inv = 1.0 / (opt.scale * alpha);
  const float Nf = float(opt.N);
  Eigen::Vector3d elo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d ehi = -elo;
  out.u.reserve(n);
  out.source.reserve(n);
  for (std::size_t i = 0; i < P.count; ++i) {
    if (!kept_by_gate(i))
      continue;
    Eigen::Vector3d xn;
    const Eigen::Vector3f u = detail::latticeOf(P[i].cast<double>(), nm, inv, &xn);
    if (!(u.minCoeff() >= 0.f) || !(u.maxCoeff() < Nf)) {
      ++out.n_dropped;
      continue;
    }
    elo = elo.cwiseMin(xn);
    ehi = ehi.cwiseMax(xn);
    if (organized)
      out.kept_of_input[i] = int(out.u.size());
    out.u.push_back(u);
    out.source.push_back(int(i));
  }
  if (!out.u.empty())
    out.extent = ehi - elo;
}

// ---- active lattice ----------------------------------------------------------------------

void ActiveLattice::reset(int N)
{
  if (N < 1 || N > 1000)
    throw Error("ActiveLattice: N = " + std::to_string(N) + " out of range");
  const std::size_t D = std::size_t(N) + 3;
  if (N != N_ || grid_.size() != D * D * D) {
    N_ = N;
    grid_.assign(D * D * D, 0);
    col_begin_.assign(D * D + 1, 0);
  }
  else if (hi_.x() >= lo_.x()) {
    for (int gx = lo_.x(); gx <= hi_.x(); ++gx)
      for (int gy = lo_.y(); gy <= hi_.y(); ++gy)
        std::memset(&grid_[(std::size_t(gx) * D + gy) * D + lo_.z()], 0, std::size_t(hi_.z() - lo_.z() + 1));
  }
  lo_ = Eigen::Vector3i(0, 0, 0);
  hi_ = Eigen::Vector3i(-1, -1, -1);
  index_.clear();
  z_.clear();
  runs_.clear();
}

void ActiveLattice::build(const std::vector<Eigen::Vector3f>& u, int N)
{
  reset(N);
  const std::size_t D = std::size_t(N) + 3;
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(int(D)), hi = Eigen::Vector3i::Constant(-1);
  const float Nf = float(N);
  std::uint8_t* g = grid_.data();
  for (const Eigen::Vector3f& p : u) {
    if (!(p.minCoeff() >= 0.f) || !(p.maxCoeff() < Nf))
      continue;
    // Grid coordinate of vertex floor(u) - 1 is floor(u).
    const int fx = int(p.x()), fy = int(p.y()), fz = int(p.z());
    lo = lo.cwiseMin(Eigen::Vector3i(fx, fy, fz));
    hi = hi.cwiseMax(Eigen::Vector3i(fx + 3, fy + 3, fz + 3));
    const std::uint32_t ones = 0x01010101u;
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        std::memcpy(g + ((std::size_t(fx + a) * D + (fy + b)) * D + fz), &ones, 4);
  }
  finish(lo, hi);
}

void ActiveLattice::buildFromVertices(const std::vector<Eigen::Vector3i>& vertices, int N)
{
  reset(N);
  const std::size_t D = std::size_t(N) + 3;
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(int(D)), hi = Eigen::Vector3i::Constant(-1);
  for (const Eigen::Vector3i& c : vertices) {
    if (!inRange(c))
      throw Error("ActiveLattice: vertex (" + std::to_string(c.x()) + ", " + std::to_string(c.y()) + ", " +
                  std::to_string(c.z()) + ") is outside [-1, N+1]^3");
    const Eigen::Vector3i gc = c + Eigen::Vector3i::Ones();
    lo = lo.cwiseMin(gc);
    hi = hi.cwiseMax(gc);
    grid_[linearIndex(c)] = 1;
  }
  finish(lo, hi);
}

void ActiveLattice::finish(const Eigen::Vector3i& lo, const Eigen::Vector3i& hi)
{
  const int D = N_ + 3;
  lo_ = lo;
  hi_ = hi;
  const bool any = hi.x() >= lo.x();
  for (int gx = 0; gx < D; ++gx)
    for (int gy = 0; gy < D; ++gy) {
      col_begin_[std::size_t(gx) * D + gy] = std::uint32_t(index_.size());
      if (!any || gx < lo.x() || gx > hi.x() || gy < lo.y() || gy > hi.y())
        continue;
      const std::size_t base = (std::size_t(gx) * D + gy) * D;
      const std::uint8_t* col = grid_.data() + base;
      for (int gz = lo.z(); gz <= hi.z(); ++gz)
        if (col[gz]) {
          index_.push_back(std::uint32_t(base + gz));
          z_.push_back(std::int16_t(gz - 1));
        }
    }
  col_begin_[std::size_t(D) * D] = std::uint32_t(index_.size());
  runs_.clear();
  run_begin_.resize(std::size_t(D) * D + 1);
  for (std::size_t c = 0; c < std::size_t(D) * D; ++c) {
    run_begin_[c] = std::uint32_t(runs_.size());
    const std::uint32_t b = col_begin_[c], e = col_begin_[c + 1];
    for (std::uint32_t s = b; s < e; ++s) {
      if (s > b && z_[s] == z_[s - 1] + 1)
        runs_.back().z1 = z_[s];
      else
        runs_.push_back({z_[s], z_[s], s});
    }
  }
  run_begin_[std::size_t(D) * D] = std::uint32_t(runs_.size());
  row_y_.resize(2 * std::size_t(D));
  for (int gx = 0; gx < D; ++gx) {
    int ymin = D, ymax = -2;
    for (int gy = 0; gy < D; ++gy)
      if (col_begin_[std::size_t(gx) * D + gy] != col_begin_[std::size_t(gx) * D + gy + 1]) {
        ymin = std::min(ymin, gy - 1);
        ymax = std::max(ymax, gy - 1);
      }
    row_y_[2 * std::size_t(gx)] = ymin;
    row_y_[2 * std::size_t(gx) + 1] = ymax;
  }
}

long ActiveLattice::slotOf(const Eigen::Vector3i& c) const
{
  if (!contains(c))
    return -1;
  const std::uint32_t b = columnBegin(c.x(), c.y()), e = columnEnd(c.x(), c.y());
  const auto it = std::lower_bound(z_.begin() + b, z_.begin() + e, std::int16_t(c.z()));
  return long(it - z_.begin());
}

double evaluateIBS(const ActiveLattice& A, const std::vector<float>& weights, const Eigen::Vector3d& u)
{
  if (weights.size() != A.size())
    throw Error("evaluateIBS: weights do not match the lattice");
  double f = 0;
  detail::forEachInfluence(A, u, [&](std::uint32_t slot, double b) { f += b * weights[slot]; });
  return f;
}

bool fullySupported(const ActiveLattice& A, const Eigen::Vector3d& u)
{
  if (!u.allFinite())
    return false;
  const Eigen::Vector3i f(int(std::floor(u.x())), int(std::floor(u.y())), int(std::floor(u.z())));
  for (int a = -1; a <= 2; ++a)
    for (int b = -1; b <= 2; ++b)
      for (int c = -1; c <= 2; ++c)
        if (!A.contains(f + Eigen::Vector3i(a, b, c)))
          return false;
  return true;
}

void estimateOrganizedNormals(const PointsView& P, const NormalizedCloud& cloud, std::vector<Eigen::Vector3f>& normals)
{
  if (!P.organized() || cloud.kept_of_input.size() != P.count)
    throw Error("estimateOrganizedNormals: the input cloud is not organized (width x height)");
  const int W = P.width, H = P.height;
  normals.assign(cloud.u.size(), Eigen::Vector3f::Zero());
  auto usable = [&](int x, int y, const Eigen::Vector3f& p, Eigen::Vector3f& q) {
    if (x < 0 || y < 0 || x >= W || y >= H)
      return false;
    const std::size_t j = std::size_t(y) * W + x;
    if (cloud.kept_of_input[j] < 0)
      return false;
    q = P[j];
    return std::abs(q.z() - p.z()) <= 0.02f * p.z(); // no normal across a depth jump
  };
  for (std::size_t k = 0; k < cloud.u.size(); ++k) {
    const int i = cloud.source[k];
    const int x = i % W, y = i / W;
    const Eigen::Vector3f p = P[std::size_t(i)];
    Eigen::Vector3f l, r, t, b;
    const bool hl = usable(x - 1, y, p, l), hr = usable(x + 1, y, p, r);
    const bool ht = usable(x, y - 1, p, t), hb = usable(x, y + 1, p, b);
    if (!(hl || hr) || !(ht || hb))
      continue;
    const Eigen::Vector3f dx = (hr ? r : p) - (hl ? l : p);
    const Eigen::Vector3f dy = (hb ? b : p) - (ht ? t : p);
    Eigen::Vector3f n = dx.cross(dy);
    const float len = n.norm();
    if (!(len > 0))
      continue;
    n /= len;
    if (n.dot(p) > 0)
      n = -n; // towards the sensor at the origin
    normals[k] = n;
  }
}

std::vector<Eigen::Vector3f> extractZeroSet(const ActiveLattice& A, const std::vector<float>& weights)
{
  if (weights.size() != A.size())
    throw Error("extractZeroSet: weights do not match the lattice");
  // f at a vertex c needs the 27 vertices c-1 .. c+1 (b(+-1) = 1/6, b(0) = 4/6).
  const double beta[3] = {1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> fv(A.size(), nan);
  for (std::size_t s = 0; s < A.size(); ++s) {
    const Eigen::Vector3i c = A.vertex(s);
    double f = 0;
    bool ok = true;
    for (int a = -1; a <= 1 && ok; ++a)
      for (int b = -1; b <= 1 && ok; ++b)
        for (int z = -1; z <= 1 && ok; ++z) {
          const long q = A.slotOf(c + Eigen::Vector3i(a, b, z));
          if (q < 0) {
            ok = false;
            break;
          }
          f += beta[a + 1] * beta[b + 1] * beta[z + 1] * weights[std::size_t(q)];
        }
    if (ok)
      fv[s] = f;
  }
  std::vector<Eigen::Vector3f> pts;
  for (std::size_t s = 0; s < A.size(); ++s) {
    if (!std::isfinite(fv[s]))
      continue;
    const Eigen::Vector3i c = A.vertex(s);
    for (int ax = 0; ax < 3; ++ax) {
      const long q = A.slotOf(c + Eigen::Vector3i::Unit(ax));
      if (q < 0 || !std::isfinite(fv[std::size_t(q)]))
        continue;
      const double f0 = fv[s], f1 = fv[std::size_t(q)];
      if ((f0 < 0) == (f1 < 0))
        continue;
      const double t = f0 / (f0 - f1);
      Eigen::Vector3d p = c.cast<double>();
      p[ax] += t;
      pts.push_back(p.cast<float>());
    }
  }
  return pts;
}

} // namespace hocp
