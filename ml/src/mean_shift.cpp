#include <hocp/ml/mean_shift.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

namespace hocp::ml {

namespace {

struct CellKey {
  int x, y, z;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct CellHash {
  std::size_t operator()(const CellKey& k) const
  {
    return std::size_t(k.x) * 73856093u ^ std::size_t(k.y) * 19349663u ^ std::size_t(k.z) * 83492791u;
  }
};

// exp(x) for x in [-4.5, 0] (the kernel inside the 3-sigma cutoff) as p(x / 8)^8, p the
// degree-7 Taylor polynomial: relative error below 3e-6 there, and only arithmetic, so the
// loop over the votes vectorises (expf is a library call per vote).
inline float kernelExp(float x)
{
  const float y = x * 0.125f;
  float p = 1.f / 5040.f;
  p = p * y + 1.f / 720.f;
  p = p * y + 1.f / 120.f;
  p = p * y + 1.f / 24.f;
  p = p * y + 1.f / 6.f;
  p = p * y + 0.5f;
  p = p * y + 1.f;
  p = p * y + 1.f;
  p *= p;
  p *= p;
  return p * p;
}

// Votes one array per coordinate, what the vectorised loops read: the first n are the
// votes (the arrays may be longer).
struct VoteColumns {
  std::vector<float> x, y, z, w;
  std::size_t n = 0;
  void push(float vx, float vy, float vz, float vw)
  {
    x.push_back(vx);
    y.push_back(vy);
    z.push_back(vz);
    w.push_back(vw);
    n = x.size();
  }
  // Arrays of at least `size` (n unchanged): room to compact into.
  void growTo(std::size_t size)
  {
    x.resize(std::max(x.size(), size));
    y.resize(x.size());
    z.resize(x.size());
    w.resize(x.size());
  }
};

// One mean-shift step about m: the kernel-weighted sums of the votes within the cutoff.
// Float lanes summed apart (the order differs from a serial sum by rounding only).
void kernelSums(const VoteColumns& v, const Eigen::Vector3f& m, float inv2s2, float cut2, Eigen::Vector3d& num,
                double& den)
{
  float sx = 0, sy = 0, sz = 0, sk = 0;
  const float mx = m.x(), my = m.y(), mz = m.z();
  const float *x = v.x.data(), *y = v.y.data(), *z = v.z.data(), *w = v.w.data();
  const std::size_t n = v.n;
#pragma omp simd reduction(+ : sx, sy, sz, sk)
  for (std::size_t i = 0; i < n; ++i) {
    const float dx = x[i] - mx, dy = y[i] - my, dz = z[i] - mz;
    const float d2 = dx * dx + dy * dy + dz * dz;
    // Branch-free, so that it vectorises: outside the cutoff the weight is multiplied by 0,
    // and the exponent is clamped to the cutoff's so that no far vote makes inf * 0.
    const float inside = float(d2 <= cut2);
    const float k = w[i] * inside * kernelExp(-std::min(d2 * inv2s2, cut2 * inv2s2));
    sx += k * x[i];
    sy += k * y[i];
    sz += k * z[i];
    sk += k;
  }
  num = Eigen::Vector3d(sx, sy, sz);
  den = sk;
}

} // namespace

double rotationAngle(const Eigen::Quaternionf& a, const Eigen::Quaternionf& b)
{
  const double d = std::min(1.0, std::abs(double(a.dot(b))));
  return 2.0 * std::acos(d);
}

std::vector<TranslationMode> translationModes(const std::vector<Eigen::Vector3f>& votes,
                                              const std::vector<float>& weights, const MeanShiftOptions& o)
{
  std::vector<TranslationMode> modes;
  if (votes.empty() || votes.size() != weights.size() || !(o.sigma > 0))
    return modes;
  // Seeds: centres of mass of the heaviest cells of a histogram with cell = sigma.
  const float cell = float(o.sigma);
  std::unordered_map<CellKey, std::pair<Eigen::Vector3d, double>, CellHash> cells;
  for (std::size_t i = 0; i < votes.size(); ++i) {
    if (!(weights[i] > 0) || !votes[i].allFinite())
      continue;
    // A vote a billion cells away is no object's centre, and its cell index would not fit
    // an int (undefined; found by the depth_input fuzzer with absurd intrinsics).
    const Eigen::Vector3f in_cells = votes[i] / cell;
    if (!(in_cells.cwiseAbs().maxCoeff() < 1e9f))
      continue;
    const CellKey k{int(std::floor(in_cells.x())), int(std::floor(in_cells.y())), int(std::floor(in_cells.z()))};
    // Eigen vectors are not zero-initialised: insert an explicit zero.
    auto& c = cells.try_emplace(k, Eigen::Vector3d::Zero(), 0.0).first->second;
    c.first += weights[i] * votes[i].cast<double>();
    c.second += weights[i];
  }
  if (cells.empty())
    return modes;
  std::vector<std::pair<double, Eigen::Vector3d>> seeds;
  seeds.reserve(cells.size());
  for (const auto& [k, c] : cells)
    seeds.emplace_back(c.second, c.first / c.second);
  const std::size_t n_seeds = std::min<std::size_t>(seeds.size(), std::max(1, o.max_seeds));
  std::partial_sort(seeds.begin(), seeds.begin() + n_seeds, seeds.end(),
                    [](const auto& a, const auto& b) { return a.first > b.first; });
  seeds.resize(n_seeds);

  // Kernel terms and sums in float, vectorised (kernelSums): the votes are float and this
  // loop dominates.
  const float inv2s2 = float(1.0 / (2.0 * o.sigma * o.sigma));
  const float cut2 = float(std::pow(o.cutoff * o.sigma, 2));
  // The usable votes in columns once; each seed copies those within the cutoff plus a
  // margin (all that can reach its trajectory), so the iterations stream through them.
  VoteColumns all, near;
  for (std::size_t i = 0; i < votes.size(); ++i)
    if (weights[i] > 0 && votes[i].allFinite())
      all.push(votes[i].x(), votes[i].y(), votes[i].z(), weights[i]);
  near.growTo(all.n);
  const float gather2 = float(std::pow((o.cutoff + 2.0) * o.sigma, 2));
  for (const auto& seed : seeds) {
    Eigen::Vector3d m = seed.second;
    // Compacted branch-free (every vote is written, the end moves only for the near ones):
    // whether a vote is near is data-dependent and would mispredict.
    const float gx = float(m.x()), gy = float(m.y()), gz = float(m.z());
    std::size_t n_near = 0;
    for (std::size_t i = 0; i < all.n; ++i) {
      const float dx = all.x[i] - gx, dy = all.y[i] - gy, dz = all.z[i] - gz;
      near.x[n_near] = all.x[i];
      near.y[n_near] = all.y[i];
      near.z[n_near] = all.z[i];
      near.w[n_near] = all.w[i];
      n_near += std::size_t(dx * dx + dy * dy + dz * dz < gather2);
    }
    near.n = n_near;
    double mass = 0;
    for (int it = 0; it < o.max_iterations; ++it) {
      Eigen::Vector3d num;
      double den = 0;
      kernelSums(near, m.cast<float>(), inv2s2, cut2, num, den);
      mass = den;
      if (den <= 0)
        break;
      const Eigen::Vector3d next = num / den;
      const double step = (next - m).norm();
      m = next;
      if (step < o.tolerance * o.sigma)
        break;
      // A trajectory that reaches a converged mode ends there: stop following it.
      for (const auto& md : modes)
        if ((md.position.cast<double>() - m).norm() < 0.25 * o.sigma)
          mass = -1;
      if (mass < 0)
        break;
    }
    if (mass <= 0)
      continue;
    bool merged = false;
    for (auto& md : modes)
      if ((md.position.cast<double>() - m).norm() < o.sigma) {
        merged = true;
        if (mass > md.mass) {
          md.position = m.cast<float>();
          md.mass = mass;
        }
        break;
      }
    if (!merged)
      modes.push_back({m.cast<float>(), mass});
  }
  std::sort(modes.begin(), modes.end(), [](const auto& a, const auto& b) { return a.mass > b.mass; });
  return modes;
}

std::vector<RotationMode> rotationModes(const std::vector<Eigen::Quaternionf>& votes, const std::vector<float>& weights,
                                        const MeanShiftOptions& o)
{
  std::vector<RotationMode> modes;
  if (votes.empty() || votes.size() != weights.size() || !(o.sigma > 0))
    return modes;
  // Seeds: the heaviest votes, skipping any within sigma of a chosen one.
  std::vector<std::size_t> order(votes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return weights[a] > weights[b]; });
  std::vector<Eigen::Quaterniond> seeds;
  for (std::size_t i : order) {
    if (int(seeds.size()) >= std::max(1, o.max_seeds) || !(weights[i] > 0))
      break;
    const Eigen::Quaterniond q = votes[i].cast<double>().normalized();
    bool close = false;
    for (const auto& s : seeds)
      close = close || rotationAngle(s.cast<float>(), q.cast<float>()) < o.sigma;
    if (!close)
      seeds.push_back(q);
  }
  // theta^2 ~ 8 (1 - |q.m|) (within 1% up to the 3-sigma cutoff for sigma ~ 12 degrees):
  // no acos in the inner loop, and far votes are skipped by a dot-product test.
  const double inv2s2 = 1.0 / (2.0 * o.sigma * o.sigma);
  const double min_dot = std::cos(std::min(M_PI, o.cutoff * o.sigma) / 2.0);
  std::vector<Eigen::Vector4d> q(votes.size());
  for (std::size_t i = 0; i < votes.size(); ++i)
    q[i] = votes[i].coeffs().cast<double>();
  for (const auto& seed : seeds) {
    Eigen::Vector4d m = seed.coeffs();
    double mass = 0;
    for (int it = 0; it < o.max_iterations; ++it) {
      Eigen::Vector4d acc = Eigen::Vector4d::Zero();
      double den = 0;
      for (std::size_t i = 0; i < q.size(); ++i) {
        const double dot = m.dot(q[i]);
        const double ad = std::abs(dot);
        if (ad < min_dot || !(weights[i] > 0))
          continue;
        const double k = weights[i] * std::exp(-8.0 * (1.0 - ad) * inv2s2);
        acc += (dot < 0 ? -k : k) * q[i]; // align signs with the current mean
        den += k;
      }
      mass = den;
      if (den <= 0 || acc.norm() < 1e-12)
        break;
      const Eigen::Vector4d next = acc.normalized();
      const double step = 2.0 * std::acos(std::min(1.0, std::abs(next.dot(m))));
      m = next;
      if (step < o.tolerance * o.sigma)
        break;
    }
    Eigen::Quaterniond mq;
    mq.coeffs() = m;
    if (mass <= 0)
      continue;
    bool merged = false;
    for (auto& md : modes)
      if (rotationAngle(md.rotation, mq.cast<float>()) < o.sigma) {
        merged = true;
        if (mass > md.mass) {
          md.rotation = mq.cast<float>();
          md.mass = mass;
        }
        break;
      }
    if (!merged)
      modes.push_back({mq.cast<float>(), mass});
  }
  std::sort(modes.begin(), modes.end(), [](const auto& a, const auto& b) { return a.mass > b.mass; });
  return modes;
}

} // namespace hocp::ml
