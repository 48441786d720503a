// Patches and the HoCP histogram (method.md section 3).
#include <hocp/features/hocp.h>

#include "ibs_internal.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace hocp {

HistogramSplit HistogramSplit::forDimension(int d)
{
  switch (d) {
  case 128:
    return {4, 4, 8};
  case 256:
    return {4, 8, 8};
  case 512:
    return {4, 8, 16};
  default:
    throw Error("HoCP: descriptor dimension d = " + std::to_string(d) + " is not supported (128, 256 or 512)");
  }
}

void HoCPOptions::validate() const
{
  if (!(g > 0) || !(g <= 1))
    throw Error("HoCP: patch size g = " + std::to_string(g) + " must be in (0, 1]");
  HistogramSplit::forDimension(d);
  if (!(max_abs_weight > 0))
    throw Error("HoCP: max_abs_weight must be > 0");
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
  if (r == 0)
    return (0 * sp.h_theta + sp.h_theta / 2) * sp.h_phi + 0;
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
  split_ = split;
  const std::size_t n = std::size_t(2 * half + 1) * (2 * half + 1) * (2 * half_z + 1);
  bin_.resize(n);
  r2_.resize(angular_only ? n : 0);
  double r_min, r_max;
  hocpRadii(w, r_min, r_max);
  if (angular_only)
    r_max = r_min; // shell 0: the bin is the angular part only
  for (int a = -half; a <= half; ++a)
    for (int b = -half; b <= half; ++b) {
      const std::size_t base = columnOffset(a, b);
      for (int z = -half_z; z <= half_z; ++z) {
        bin_[base + z] = std::uint16_t(hocpBin(Eigen::Vector3i(a, b, z), r_min, r_max, split));
        if (angular_only)
          r2_[base + z] = a * a + b * b + z * z;
      }
    }
  if (2 * half_z + 1 > 2047 || split.dim() > 1024)
    throw Error("HoCP: window too large for the bin table");
  seg_at_.resize(n);
  for (int a = -half; a <= half; ++a)
    for (int b = -half; b <= half; ++b) {
      const std::size_t base = columnOffset(a, b);
      int lo = -half_z;
      for (int z = -half_z; z <= half_z; ++z)
        if (z == half_z || bin_[base + z + 1] != bin_[base + z]) {
          for (int q = lo; q <= z; ++q)
            seg_at_[base + q] =
                std::uint32_t(bin_[base + z]) | (std::uint32_t(z - q) << 10) | (std::uint32_t(q - lo) << 21);
          lo = z + 1;
        }
    }
}

FarthestShells::FarthestShells(std::int32_t max_r2, const HistogramSplit& split)
    : h_r_(std::min(split.h_r, 16)), shell_stride_(split.h_theta * split.h_phi)
{
  const double r_max = std::sqrt(double(max_r2)), r_min = std::max(1.0, r_max / 16.0);
  for (int q = 1; q < h_r_; ++q) {
    const double rk =
        r_max > r_min ? r_min * std::pow(r_max / r_min, double(q) / h_r_) : std::numeric_limits<double>::infinity();
    t2_[q] = rk * rk;
  }
}

float PatchSet::mass(std::size_t i) const
{
  float m = 0;
  for (int k = 0; k < d; ++k)
    m += histogram(i)[k];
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
    if (e.w == w && e.N == N)
      return e.table;
  if (cache_.size() >= 32)
    cache_.pop_front();
  cache_.push_back(Entry{w, N, BinTable{}});
  const int half = w / 2;
  const int half_z = opt_.depth_range == DepthRange::Cube ? half : N + 2;
  cache_.back().table.build(half, half_z, split_, opt_.r_max == RMaxMode::FarthestMember, w);
  return cache_.back().table;
}

namespace {

// Interleaved histogram copies (by window column y): consecutive columns mostly add to
// the same bins, and one copy would chain every add behind the previous store.
constexpr int kCopies = 4;

/** The plain path of one patch (counts, fixed r_max): runs of consecutive z in A meet
 *  segments of equal bins in the table columns; whole overlaps are added at once.
 *  kCopies interleaved histograms (by window column y) of d + 4 counters each (the last 4
 *  absorb the masked adds). The member count is the sum of the d real bins. */
template <bool kKeep>
void plainPatch(const ActiveLattice& A, const BinTable& T, const Eigen::Vector3i& c0, int d,
                std::uint32_t* __restrict hc, std::vector<MemberRun>& out_runs)
{
  const int N = A.N(), D = N + 3, half = T.half(), half_z = T.halfZ();
  const int x0 = std::max(c0.x() - half, -1), x1 = std::min(c0.x() + half, N + 1);
  const int y0 = std::max(c0.y() - half, -1), y1 = std::min(c0.y() + half, N + 1);
  const int zlo = c0.z() - half_z, zhi = c0.z() + half_z, cz = c0.z();
  const std::uint32_t* __restrict RB = A.runBeginTable();
  const ActiveLattice::Run* __restrict runs = A.runs().data();
  const std::uint32_t* __restrict SA = T.segmentTable();
  const int W = 2 * half + 1, H = 2 * half_z + 1;
  for (int x = x0; x <= x1; ++x) {
    const int a = x - c0.x();
    const std::size_t lat = std::size_t(x + 1) * D + 1;                 // + y
    const std::size_t tcol = std::size_t(a + half) * W + half - c0.y(); // + y
    const int ya = std::max(y0, A.rowMinY(x)), yb = std::min(y1, A.rowMaxY(x));
    for (int y = ya; y <= yb; ++y) {
      const std::uint32_t rb = RB[lat + y], re = RB[lat + y + 1];
      if (rb == re)
        continue;
      const std::uint32_t* E = SA + (tcol + y) * H + half_z;
      std::uint32_t* h = hc + std::size_t(y & (kCopies - 1)) * (d + 4);
      for (std::uint32_t j = rb; j < re; ++j) {
        const ActiveLattice::Run R = runs[j];
        const int lo = std::max(int(R.z0), zlo) - cz, hi = std::min(int(R.z1), zhi) - cz;
        if (lo > hi)
          continue;
        // The segments of the run's two ends are loaded independently; a third (middle)
        // one without a branch; more in a loop (a run crosses 2.6 segments on average).
        const std::uint32_t e0 = E[lo], e1 = E[hi];
        const int e0_hi = lo + BinTable::segmentForward(e0), e1_lo = hi - BinTable::segmentBack(e1);
        h[BinTable::segmentBin(e0)] += std::uint32_t(std::min(e0_hi, hi) - lo + 1);
        const bool two = e0_hi < hi;
        h[two ? BinTable::segmentBin(e1) : d] += std::uint32_t(hi - std::max(e1_lo, lo) + 1);
        int z = e0_hi + 1;
        const int zm = std::min(z, hi);
        const std::uint32_t em = E[zm];
        const int em_hi = zm + BinTable::segmentForward(em);
        const bool mid = z < e1_lo;
        h[mid ? BinTable::segmentBin(em) : d + 1] += std::uint32_t(em_hi - z + 1);
        z = mid ? em_hi + 1 : z;
        while (z < e1_lo) {
          const std::uint32_t e = E[z];
          const int e_hi = z + BinTable::segmentForward(e);
          h[BinTable::segmentBin(e)] += std::uint32_t(e_hi - z + 1);
          z = e_hi + 1;
        }
        if (kKeep)
          out_runs.push_back({std::int16_t(a), std::int16_t(y - c0.y()), std::int16_t(lo), std::uint16_t(hi - lo + 1),
                              R.slot0 + std::uint32_t(lo + cz - R.z0)});
      }
    }
  }
}

} // namespace

void HoCPExtractor::compute(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& centres, int w, PatchSet& out,
                            const std::vector<float>* weights)
{
  if (w < 0)
    throw Error("HoCP: window size w = " + std::to_string(w) + " must be >= 0");
  const bool filter = std::isfinite(opt_.max_abs_weight);
  const bool weighted = opt_.weighting == HistogramWeighting::AbsWeight;
  if ((weighted || filter) && (!weights || weights->size() != A.size()))
    throw Error("HoCP: the |w|-weighted histogram / weight threshold needs one weight per active control point");
  const BinTable& T = table(w, A.N());
  const int d = split_.dim(), N = A.N(), half = T.half(), half_z = T.halfZ();
  const bool keep = opt_.keep_members;
  const bool farthest = opt_.r_max == RMaxMode::FarthestMember;
  const float thr = opt_.max_abs_weight;
  // The plain path (counts, fixed r_max) works on runs of consecutive z.
  const bool plain = !weighted && !filter && !farthest;
  const float* W = (weighted || filter) ? weights->data() : nullptr;

  const std::size_t n = centres.size();
  out.d = d;
  out.window = w;
  out.n = n;
  out.centre.resize(n);
  out.valid.resize(n);
  out.member_count.resize(n);
  out.run_begin.resize(n + 1);
  out.runs.clear();
  out.histograms.resize(n * std::size_t(d));
  const std::int16_t* Z = A.slotZ().data();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  hist_.resize(kCopies * std::size_t(d + 4));
  std::uint32_t* hc = hist_.data();

  for (std::size_t i = 0; i < n; ++i) {
    out.run_begin[i] = std::uint32_t(out.runs.size());
    float* hist = out.histograms.data() + i * d;
    const Eigen::Vector3f& cu = centres[i];
    if (!cu.allFinite()) {
      out.valid[i] = 0;
      out.member_count[i] = 0;
      out.centre[i] = Eigen::Vector3i::Constant(std::numeric_limits<int>::min());
      std::fill(hist, hist + d, nan);
      continue;
    }
    const Eigen::Vector3i c0(int(std::lround(cu.x())), int(std::lround(cu.y())), int(std::lround(cu.z())));
    out.centre[i] = c0;
    out.valid[i] = 1;
    std::fill(hist, hist + d, 0.f);
    if (plain)
      std::fill(hc, hc + kCopies * (d + 4), 0u);
    std::uint32_t count = 0;
    const int x0 = std::max(c0.x() - half, -1), x1 = std::min(c0.x() + half, N + 1);
    const int y0 = std::max(c0.y() - half, -1), y1 = std::min(c0.y() + half, N + 1);
    const int zlo = c0.z() - half_z, zhi = c0.z() + half_z, cz = c0.z();
    if (plain) {
      if (keep)
        plainPatch<true>(A, T, c0, d, hc, out.runs);
      else
        plainPatch<false>(A, T, c0, d, hc, out.runs);
      for (int q = 0; q < d; ++q) {
        std::uint32_t sum = 0;
        for (int k = 0; k < kCopies; ++k)
          sum += hc[std::size_t(k) * (d + 4) + q];
        hist[q] = float(sum);
        count += sum;
      }
      out.member_count[i] = count;
      continue;
    }
    pending_.clear();
    std::int32_t max_r2 = 0;
    for (int x = x0; x <= x1; ++x) {
      const std::int16_t a = std::int16_t(x - c0.x());
      for (int y = y0; y <= y1; ++y) {
        const std::int16_t b = std::int16_t(y - c0.y());
        const std::uint16_t* bins = T.bins(a, b);
        std::uint32_t s = A.columnBegin(x, y);
        const std::uint32_t e = A.columnEnd(x, y);
        if (s == e)
          continue;
        while (s < e && Z[s] < zlo)
          ++s;
        const std::int32_t* r2 = farthest ? T.r2(a, b) : nullptr;
        std::uint32_t r0 = s, last = s; // current run [r0, last)
        for (; s < e && Z[s] <= zhi; ++s) {
          const int dz = Z[s] - cz;
          float inc = 1.f;
          if (W) {
            const float aw = std::abs(W[s]);
            if (filter && aw > thr)
              continue;
            if (weighted)
              inc = aw;
          }
          if (farthest) {
            pending_.push_back({bins[dz], r2[dz], inc});
            max_r2 = std::max(max_r2, r2[dz]);
          }
          else {
            hist[bins[dz]] += inc;
          }
          ++count;
          if (keep) {
            if (s != last || (s > r0 && Z[s] != Z[s - 1] + 1)) {
              if (last > r0)
                out.runs.push_back({a, b, std::int16_t(Z[r0] - cz), std::uint16_t(last - r0), r0});
              r0 = s;
            }
            last = s + 1;
          }
        }
        if (keep && last > r0)
          out.runs.push_back({a, b, std::int16_t(Z[r0] - cz), std::uint16_t(last - r0), r0});
      }
    }
    if (farthest && !pending_.empty()) {
      const FarthestShells shells(max_r2, split_);
      for (const Pending& p : pending_)
        hist[shells.bin(p.r2, p.bin)] += p.inc;
    }
    out.member_count[i] = count;
  }
  out.run_begin[n] = std::uint32_t(out.runs.size());
}

void centresByStride(const NormalizedCloud& cloud, int stride, std::vector<int>& pixels)
{
  if (stride < 1)
    throw Error("HoCP: patch stride " + std::to_string(stride) + " must be >= 1");
  if (cloud.width <= 0 || cloud.height <= 0)
    throw Error("HoCP: patch centres by stride need an organized cloud (width x height)");
  pixels.clear();
  for (int y = 0; y < cloud.height; y += stride)
    for (int x = 0; x < cloud.width; x += stride) {
      const int i = y * cloud.width + x;
      if (cloud.kept_of_input[std::size_t(i)] >= 0)
        pixels.push_back(i);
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
    if (it != cloud.source.end() && *it == inputs[k])
      centres[k] = cloud.u[std::size_t(it - cloud.source.begin())];
  }
}

void HoCPComputer::prepare(const PointsView& points)
{
  normalize(points, normalization, cloud_);
  if (hocp.needsWeights()) {
    if (!points.organized())
      throw Error("HoCP: the |w| histogram / weight threshold needs an organized cloud (the normals of the "
                  "weight fit come from pixel neighbours)");
    estimateOrganizedNormals(points, cloud_, normals_);
  }
}

void HoCPComputer::computePrepared(const std::vector<int>& centre_inputs)
{
  if (&centre_inputs != &inputs_)
    inputs_ = centre_inputs;
  centresOfInputs(cloud_, inputs_, centres_);
  describeCentres();
}

void HoCPComputer::computePreparedAt(const std::vector<Eigen::Vector3f>& centre_points)
{
  inputs_.assign(centre_points.size(), -1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Normalization& nm = cloud_.norm;
  const double inv = 1.0 / (nm.scale * nm.alpha);
  const float Nf = float(nm.N);
  centres_.resize(centre_points.size());
  for (std::size_t k = 0; k < centre_points.size(); ++k) {
    // What normalize() keeps: finite, through the depth gate, inside the cube [0, N)^3
    // (with the same rounding).
    const Eigen::Vector3f& X = centre_points[k];
    centres_[k] = Eigen::Vector3f::Constant(nan);
    if (!X.allFinite() || !(X.z() > 0.f) || !detail::keptByDepthGate(X.z(), normalization, cloud_.depth_median))
      continue;
    const Eigen::Vector3f u = detail::latticeOf(X.cast<double>(), nm, inv);
    if (u.minCoeff() >= 0.f && u.maxCoeff() < Nf)
      centres_[k] = u;
  }
  describeCentres();
}

void HoCPComputer::describeCentres()
{
  lattice_.build(cloud_.u, normalization.N);
  const HoCPOptions& cur = extractor_.options();
  if (cur.g != hocp.g || cur.d != hocp.d || cur.window != hocp.window || cur.depth_range != hocp.depth_range ||
      cur.r_max != hocp.r_max || cur.weighting != hocp.weighting || cur.max_abs_weight != hocp.max_abs_weight ||
      cur.keep_members != hocp.keep_members)
    extractor_.setOptions(hocp);
  const std::vector<float>* weights = nullptr;
  if (hocp.needsWeights()) {
    if (normals_.size() != cloud_.u.size())
      throw Error("HoCP: weights are needed but prepare() saw options without them");
    fit_ = hocp.solver == WeightSolver::LeastSquares ? fitLeastSquares(lattice_, cloud_.u, normals_)
                                                     : fitMultilevel(lattice_, cloud_.u, normals_);
    weights = &fit_.weights;
  }
  extractor_.compute(lattice_, centres_, windowSize(hocp, normalization.N, cloud_.extent), patches_, weights);
}

void HoCPComputer::compute(const PointsView& points, const std::vector<int>& centre_inputs)
{
  prepare(points);
  computePrepared(centre_inputs);
}

void HoCPComputer::computeStride(const PointsView& points, int stride)
{
  if (stride < 1)
    throw Error("HoCP: patch stride " + std::to_string(stride) + " must be >= 1");
  if (!points.organized())
    throw Error("HoCP: patch centres by stride need an organized cloud (width x height)");
  prepare(points);
  centresByStride(cloud_, stride, inputs_);
  computePrepared(inputs_);
}

namespace {
// Each choice's names, the one written first, older spellings after it (read, never written).
template <typename E>
struct ChoiceTable {
  std::vector<std::pair<const char*, E>> names;
  std::size_t written; // how many of names are written names (one per value)
};
template <typename E>
const ChoiceTable<E>& choices();
template <>
const ChoiceTable<WindowMode>& choices()
{
  static const ChoiceTable<WindowMode> t{{{"fixed", WindowMode::Fixed}, {"paper", WindowMode::PaperLiteral}}, 2};
  return t;
}
template <>
const ChoiceTable<DepthRange>& choices()
{
  static const ChoiceTable<DepthRange> t{{{"cube", DepthRange::Cube}, {"column", DepthRange::Column}}, 2};
  return t;
}
template <>
const ChoiceTable<RMaxMode>& choices()
{
  static const ChoiceTable<RMaxMode> t{{{"fixed", RMaxMode::Fixed}, {"farthest", RMaxMode::FarthestMember}}, 2};
  return t;
}
template <>
const ChoiceTable<HistogramWeighting>& choices()
{
  static const ChoiceTable<HistogramWeighting> t{
      {{"count", HistogramWeighting::Count}, {"abs_weight", HistogramWeighting::AbsWeight}}, 2};
  return t;
}
template <>
const ChoiceTable<WeightSolver>& choices()
{
  static const ChoiceTable<WeightSolver> t{{{"multilevel", WeightSolver::Multilevel},
                                            {"least_squares", WeightSolver::LeastSquares},
                                            {"fast", WeightSolver::Multilevel},
                                            {"exact", WeightSolver::LeastSquares}},
                                           2};
  return t;
}
template <typename E>
const char* nameOf(E v)
{
  const auto& t = choices<E>();
  for (std::size_t i = 0; i < t.written; ++i)
    if (t.names[i].second == v)
      return t.names[i].first;
  return "?"; // (an enum value outside the declared ones)
}
} // namespace

const char* choiceName(WindowMode v) { return nameOf(v); }
const char* choiceName(DepthRange v) { return nameOf(v); }
const char* choiceName(RMaxMode v) { return nameOf(v); }
const char* choiceName(HistogramWeighting v) { return nameOf(v); }
const char* choiceName(WeightSolver v) { return nameOf(v); }

template <typename E>
E choiceNamed(const std::string& name, const std::string& what)
{
  for (const auto& [n, v] : choices<E>().names)
    if (name == n)
      return v;
  throw Error(what + " is '" + name + "', not one of " + choiceNames<E>());
}

template <typename E>
std::string choiceNames(const std::string& separator)
{
  std::string all;
  for (const auto& n : choices<E>().names)
    all += (all.empty() ? "" : separator) + std::string(n.first);
  return all;
}

template WindowMode choiceNamed<WindowMode>(const std::string&, const std::string&);
template DepthRange choiceNamed<DepthRange>(const std::string&, const std::string&);
template RMaxMode choiceNamed<RMaxMode>(const std::string&, const std::string&);
template HistogramWeighting choiceNamed<HistogramWeighting>(const std::string&, const std::string&);
template WeightSolver choiceNamed<WeightSolver>(const std::string&, const std::string&);
template std::string choiceNames<WindowMode>(const std::string&);
template std::string choiceNames<DepthRange>(const std::string&);
template std::string choiceNames<RMaxMode>(const std::string&);
template std::string choiceNames<HistogramWeighting>(const std::string&);
template std::string choiceNames<WeightSolver>(const std::string&);

} // namespace hocp
