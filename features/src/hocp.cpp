// Patches and the HoCP histogram (method.md section 3).
#include <hocp/features/hocp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace hocp {

HistogramSplit HistogramSplit::forDimension(int d)
{
  switch (d) {
  case 128: return {4, 4, 8};
  case 256: return {4, 8, 8};
  case 512: return {4, 8, 16};
  default:
    throw Error("HoCP: descriptor dimension d = " + std::to_string(d) + " is not supported (128, 256 or 512)");
  }
}

void HoCPOptions::validate() const
{
  if (!(g > 0) || !(g <= 1)) throw Error("HoCP: patch size g = " + std::to_string(g) + " must be in (0, 1]");
  HistogramSplit::forDimension(d);
  if (!(max_abs_weight > 0)) throw Error("HoCP: max_abs_weight must be > 0");
}

int windowSize(const HoCPOptions& opt, int N, const Eigen::Vector3d& extent)
{
  const double e = opt.window == WindowMode::Fixed ? 1.0 : std::max(extent.x(), extent.y());
  return int(std::lround(opt.g * N * e));
}

void hocpRadii(int w, double& r_min, double& r_max)
{
  r_max = double(w) / std::sqrt(2.0);
  r_min = std::max(1.0, r_max / 16.0);
}

int hocpBin(const Eigen::Vector3i& v, double r_min, double r_max, const HistogramSplit& sp)
{
  const double pi = 3.14159265358979323846;
  const double r = v.cast<double>().norm();
  if (r == 0) return (0 * sp.h_theta + sp.h_theta / 2) * sp.h_phi + 0;
  int tr = 0;
  if (r_max > r_min) {
    tr = int(std::floor(sp.h_r * std::log(std::max(r, r_min) / r_min) / std::log(r_max / r_min)));
    tr = std::clamp(tr, 0, sp.h_r - 1);
  }
  int tt = int(std::floor(sp.h_theta * (1.0 + v.z() / r) / 2.0));
  tt = std::clamp(tt, 0, sp.h_theta - 1);
  int tp = int(std::floor(sp.h_phi * (std::atan2(double(v.y()), double(v.x())) + pi) / (2 * pi)));
  tp = ((tp % sp.h_phi) + sp.h_phi) % sp.h_phi;
  return (tr * sp.h_theta + tt) * sp.h_phi + tp;
}

void BinTable::build(int half, int half_z, const HistogramSplit& split, bool angular_only, int w)
{
  half_ = half;
  half_z_ = half_z;
  const std::size_t n = std::size_t(2 * half + 1) * (2 * half + 1) * (2 * half_z + 1);
  bin_.resize(n);
  r2_.resize(angular_only ? n : 0);
  double r_min, r_max;
  hocpRadii(w, r_min, r_max);
  if (angular_only) r_max = r_min; // shell 0: the bin is the angular part only
  for (int a = -half; a <= half; ++a)
    for (int b = -half; b <= half; ++b) {
      const std::size_t base = columnOffset(a, b);
      for (int z = -half_z; z <= half_z; ++z) {
        bin_[base + z] = std::uint16_t(hocpBin(Eigen::Vector3i(a, b, z), r_min, r_max, split));
        if (angular_only) r2_[base + z] = a * a + b * b + z * z;
      }
    }
}

float PatchSet::mass(std::size_t i) const
{
  float m = 0;
  for (int k = 0; k < d; ++k) m += histogram(i)[k];
  return m;
}

HoCPExtractor::HoCPExtractor(const HoCPOptions& opt) { setOptions(opt); }

void HoCPExtractor::setOptions(const HoCPOptions& opt)
{
  opt.validate();
  opt_ = opt;
  split_ = HistogramSplit::forDimension(opt.d);
  cache_.clear();
}

const BinTable& HoCPExtractor::table(int w, int N)
{
  for (const Entry& e : cache_)
    if (e.w == w && e.N == N) return e.table;
  cache_.push_back(Entry{w, N, BinTable{}});
  const int half = w / 2;
  const int half_z = opt_.depth_range == DepthRange::Cube ? half : N + 2;
  cache_.back().table.build(half, half_z, split_, opt_.r_max == RMaxMode::FarthestMember, w);
  return cache_.back().table;
}

void HoCPExtractor::compute(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& centres, int w,
                            PatchSet& out, const std::vector<float>* weights)
{
  if (w < 0) throw Error("HoCP: window size w = " + std::to_string(w) + " must be >= 0");
  const bool need_w = opt_.weighting == HistogramWeighting::AbsWeight || std::isfinite(opt_.max_abs_weight);
  if (need_w && (!weights || weights->size() != A.size()))
    throw Error("HoCP: the |w|-weighted histogram / weight threshold needs one weight per active control point");
  const BinTable& T = table(w, A.N());
  const int d = split_.dim(), N = A.N(), half = T.half(), half_z = T.halfZ();
  const bool keep = opt_.keep_members;
  const bool farthest = opt_.r_max == RMaxMode::FarthestMember;
  const float thr = opt_.max_abs_weight;
  const bool filter = std::isfinite(thr);
  const bool weighted = opt_.weighting == HistogramWeighting::AbsWeight;
  const float* W = weights ? weights->data() : nullptr;

  const std::size_t n = centres.size();
  out.d = d;
  out.window = w;
  out.n = n;
  out.centre.resize(n);
  out.valid.resize(n);
  out.member_count.resize(n);
  out.member_begin.resize(n + 1);
  out.members.clear();
  out.member_slot.clear();
  out.histograms.resize(n * std::size_t(d));
  const auto& Z = A.slotZ();
  const float nan = std::numeric_limits<float>::quiet_NaN();

  // Farthest-member mode: the members' angular bins and r^2 are gathered first.
  struct Pending {
    std::uint16_t bin;
    std::int32_t r2;
    float inc;
  };
  thread_local std::vector<Pending> pending;

  for (std::size_t i = 0; i < n; ++i) {
    out.member_begin[i] = std::uint32_t(out.members.size());
    float* hist = out.histograms.data() + i * d;
    const Eigen::Vector3f& cu = centres[i];
    if (!cu.allFinite()) {
      out.valid[i] = 0;
      out.member_count[i] = 0;
      out.centre[i] = Eigen::Vector3i::Constant(std::numeric_limits<int>::min());
      std::fill(hist, hist + d, nan);
      continue;
    }
    std::fill(hist, hist + d, 0.f);
    const Eigen::Vector3i c0(int(std::lround(cu.x())), int(std::lround(cu.y())), int(std::lround(cu.z())));
    out.centre[i] = c0;
    out.valid[i] = 1;
    std::uint32_t count = 0;
    const int x0 = std::max(c0.x() - half, -1), x1 = std::min(c0.x() + half, N + 1);
    const int y0 = std::max(c0.y() - half, -1), y1 = std::min(c0.y() + half, N + 1);
    const int zlo = c0.z() - half_z, zhi = c0.z() + half_z;
    pending.clear();
    std::int32_t max_r2 = 0;
    for (int x = x0; x <= x1; ++x)
      for (int y = y0; y <= y1; ++y) {
        std::uint32_t s = A.columnBegin(x, y);
        const std::uint32_t e = A.columnEnd(x, y);
        if (s == e) continue;
        while (s < e && Z[s] < zlo) ++s;
        const std::uint16_t* bins = T.bins(x - c0.x(), y - c0.y());
        const std::int32_t* r2 = farthest ? T.r2(x - c0.x(), y - c0.y()) : nullptr;
        for (; s < e && Z[s] <= zhi; ++s) {
          const int dz = Z[s] - c0.z();
          float inc = 1.f;
          if (W) {
            const float aw = std::abs(W[s]);
            if (filter && aw > thr) continue;
            if (weighted) inc = aw;
          }
          if (farthest) {
            pending.push_back({bins[dz], r2[dz], inc});
            max_r2 = std::max(max_r2, r2[dz]);
          } else {
            hist[bins[dz]] += inc;
          }
          ++count;
          if (keep) {
            out.members.push_back({std::int16_t(x - c0.x()), std::int16_t(y - c0.y()), std::int16_t(dz)});
            out.member_slot.push_back(s);
          }
        }
      }
    if (farthest && !pending.empty()) {
      // Shell k starts at r_k = r_min (r_max / r_min)^(k / h_r), r_min = max(1, r_max / 16).
      const double r_max = std::sqrt(double(max_r2)), r_min = std::max(1.0, r_max / 16.0);
      double t2[16];
      const int hr = split_.h_r;
      for (int k = 1; k < hr; ++k) {
        const double rk = r_max > r_min ? r_min * std::pow(r_max / r_min, double(k) / hr)
                                        : std::numeric_limits<double>::infinity();
        t2[k] = rk * rk;
      }
      const int shell_stride = split_.h_theta * split_.h_phi;
      for (const Pending& p : pending) {
        int tr = 0;
        while (tr + 1 < hr && double(p.r2) >= t2[tr + 1]) ++tr;
        // r = 0 stays in (0, h_theta / 2, 0).
        hist[(p.r2 == 0 ? 0 : tr * shell_stride) + p.bin] += p.inc;
      }
    }
    out.member_count[i] = count;
  }
  out.member_begin[n] = std::uint32_t(out.members.size());
}

void centresByStride(const NormalizedCloud& cloud, int stride, std::vector<int>& pixels)
{
  if (stride < 1) throw Error("HoCP: patch stride " + std::to_string(stride) + " must be >= 1");
  if (cloud.width <= 0 || cloud.height <= 0)
    throw Error("HoCP: patch centres by stride need an organized cloud (width x height)");
  pixels.clear();
  for (int y = 0; y < cloud.height; y += stride)
    for (int x = 0; x < cloud.width; x += stride) {
      const int i = y * cloud.width + x;
      if (cloud.kept_of_input[std::size_t(i)] >= 0) pixels.push_back(i);
    }
}

void centresOfInputs(const NormalizedCloud& cloud, const std::vector<int>& inputs,
                     std::vector<Eigen::Vector3f>& centres)
{
  const float nan = std::numeric_limits<float>::quiet_NaN();
  centres.assign(inputs.size(), Eigen::Vector3f::Constant(nan));
  if (!cloud.kept_of_input.empty()) {
    for (std::size_t k = 0; k < inputs.size(); ++k) {
      const int i = inputs[k];
      if (i >= 0 && std::size_t(i) < cloud.kept_of_input.size() && cloud.kept_of_input[std::size_t(i)] >= 0)
        centres[k] = cloud.u[std::size_t(cloud.kept_of_input[std::size_t(i)])];
    }
    return;
  }
  // Unorganized: source is increasing, so look the inputs up by binary search.
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    const auto it = std::lower_bound(cloud.source.begin(), cloud.source.end(), inputs[k]);
    if (it != cloud.source.end() && *it == inputs[k]) centres[k] = cloud.u[std::size_t(it - cloud.source.begin())];
  }
}

void HoCPComputer::prepare(const PointsView& points) { normalize(points, normalization, cloud_); }

void HoCPComputer::computePrepared(const std::vector<int>& centre_inputs)
{
  if (&centre_inputs != &inputs_) inputs_ = centre_inputs;
  lattice_.build(cloud_.u, normalization.N);
  const HoCPOptions& cur = extractor_.options();
  if (cur.g != hocp.g || cur.d != hocp.d || cur.window != hocp.window || cur.depth_range != hocp.depth_range ||
      cur.r_max != hocp.r_max || cur.weighting != hocp.weighting || cur.max_abs_weight != hocp.max_abs_weight ||
      cur.keep_members != hocp.keep_members)
    extractor_.setOptions(hocp);
  centresOfInputs(cloud_, inputs_, centres_);
  extractor_.compute(lattice_, centres_, windowSize(hocp, normalization.N, cloud_.extent), patches_);
}

void HoCPComputer::compute(const PointsView& points, const std::vector<int>& centre_inputs)
{
  prepare(points);
  computePrepared(centre_inputs);
}

void HoCPComputer::computeStride(const PointsView& points, int stride)
{
  if (stride < 1) throw Error("HoCP: patch stride " + std::to_string(stride) + " must be >= 1");
  if (!points.organized()) throw Error("HoCP: patch centres by stride need an organized cloud (width x height)");
  prepare(points);
  centresByStride(cloud_, stride, inputs_);
  computePrepared(inputs_);
}

} // namespace hocp
