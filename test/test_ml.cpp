// Hough-forest building blocks: mean shift on votes with outliers, split quality.
#include <hocp/ml/mean_shift.h>
#include <hocp/ml/split_quality.h>
#include <hocp/core/camera.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <limits>
#include <map>
#include <random>

using namespace hocp::ml;

namespace {
Eigen::Quaternionf randomRotation(std::mt19937& rng)
{
  std::normal_distribution<float> n(0, 1);
  Eigen::Quaternionf q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized();
}

Eigen::Quaternionf perturb(const Eigen::Quaternionf& q, double sigma_rad, std::mt19937& rng)
{
  std::normal_distribution<double> n(0, sigma_rad);
  const Eigen::Vector3d w(n(rng), n(rng), n(rng));
  const Eigen::Quaternionf d(
      Eigen::AngleAxisd(w.norm(), w.norm() > 0 ? w.normalized() : Eigen::Vector3d::UnitX()).cast<float>());
  return (q * d).normalized();
}
} // namespace

TEST(MeanShift, FindsTheStrongestCentreAmongOutliers)
{
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0, 0.004f);
  std::uniform_real_distribution<float> u(-0.3f, 0.3f);
  const Eigen::Vector3f a(0.05f, -0.02f, 0.8f), b(-0.1f, 0.05f, 0.9f);
  std::vector<Eigen::Vector3f> votes;
  std::vector<float> w;
  for (int i = 0; i < 600; ++i) {
    votes.push_back(a + Eigen::Vector3f(n(rng), n(rng), n(rng)));
    w.push_back(1.f);
  }
  for (int i = 0; i < 400; ++i) {
    votes.push_back(b + Eigen::Vector3f(n(rng), n(rng), n(rng)));
    w.push_back(1.f);
  }
  for (int i = 0; i < 1500; ++i) { // 60% of the votes are uniform clutter
    votes.push_back(Eigen::Vector3f(u(rng), u(rng), 0.85f + u(rng)));
    w.push_back(1.f);
  }
  MeanShiftOptions o;
  o.sigma = 0.01;
  const auto modes = translationModes(votes, w, o);
  ASSERT_GE(modes.size(), 2u);
  EXPECT_LT((modes[0].position - a).norm(), 0.002f);
  EXPECT_LT((modes[1].position - b).norm(), 0.002f);
  EXPECT_GT(modes[0].mass, modes[1].mass);
  // Weights matter: making cluster b heavier swaps the order.
  for (int i = 600; i < 1000; ++i)
    w[i] = 3.f;
  EXPECT_LT((translationModes(votes, w, o)[0].position - b).norm(), 0.002f);
  EXPECT_TRUE(translationModes({}, {}, o).empty());
}

// The vectorised kernel (a polynomial exp in float, float sums) against the mean shift
// done in double with std::exp, from the mode it found: one step moves it by less than
// 1e-4 sigma, so it is the double fixed point too. Votes far away or not finite change
// nothing and give no NaN.
TEST(MeanShift, TranslationModeIsTheDoublePrecisionFixedPointAndFarVotesAreHarmless)
{
  std::mt19937 rng(11);
  std::normal_distribution<float> n(0.f, 0.01f);
  const Eigen::Vector3f a(0.05f, -0.02f, 0.8f);
  std::vector<Eigen::Vector3f> votes;
  std::vector<float> w;
  std::uniform_real_distribution<float> weight(0.2f, 2.f);
  for (int i = 0; i < 20000; ++i) {
    votes.push_back(a + Eigen::Vector3f(n(rng), n(rng), n(rng)));
    w.push_back(weight(rng));
  }
  MeanShiftOptions o;
  o.sigma = 0.01;
  o.tolerance = 1e-4;
  o.max_iterations = 200;
  const auto modes = translationModes(votes, w, o);
  ASSERT_FALSE(modes.empty());
  const Eigen::Vector3d m = modes[0].position.cast<double>();
  Eigen::Vector3d num = Eigen::Vector3d::Zero();
  double den = 0;
  for (std::size_t i = 0; i < votes.size(); ++i) {
    const double d2 = (votes[i].cast<double>() - m).squaredNorm();
    if (d2 > std::pow(o.cutoff * o.sigma, 2))
      continue;
    const double k = w[i] * std::exp(-d2 / (2 * o.sigma * o.sigma));
    num += k * votes[i].cast<double>();
    den += k;
  }
  EXPECT_LT((num / den - m).norm(), 1e-4 * o.sigma) << "one double step from the mode";
  EXPECT_NEAR(modes[0].mass, den, 1e-4 * den);
  // Far and non-finite votes: the same mode, finite.
  auto more = votes;
  auto more_w = w;
  for (const Eigen::Vector3f& far :
       {Eigen::Vector3f(0.05f, -0.02f, 1e6f), Eigen::Vector3f(1e30f, 0, 0),
        Eigen::Vector3f(Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN())),
        Eigen::Vector3f(0.05f + 0.08f, -0.02f, 0.8f)}) {
    more.push_back(far);
    more_w.push_back(5.f);
  }
  const auto again = translationModes(more, more_w, o);
  ASSERT_FALSE(again.empty());
  EXPECT_TRUE(again[0].position.allFinite());
  EXPECT_LT((again[0].position - modes[0].position).norm(), 1e-3 * o.sigma);
}

TEST(MeanShift, RotationModeIgnoresQuaternionSignAndOutliers)
{
  std::mt19937 rng(5);
  const Eigen::Quaternionf q0 = randomRotation(rng);
  std::vector<Eigen::Quaternionf> votes;
  std::vector<float> w;
  for (int i = 0; i < 300; ++i) {
    Eigen::Quaternionf q = perturb(q0, 5.0 * M_PI / 180, rng);
    if (i % 2)
      q.coeffs() = -q.coeffs(); // the same rotation
    votes.push_back(q);
    w.push_back(1.f);
  }
  for (int i = 0; i < 600; ++i) {
    votes.push_back(randomRotation(rng));
    w.push_back(1.f);
  }
  MeanShiftOptions o;
  o.sigma = 12.0 * M_PI / 180;
  o.max_seeds = 40;
  const auto modes = rotationModes(votes, w, o);
  ASSERT_FALSE(modes.empty());
  EXPECT_LT(rotationAngle(modes[0].rotation, q0), 2.0 * M_PI / 180);
}

TEST(SplitQuality, TheSeparatingResponseWins)
{
  // Two clusters of offsets and rotations. The "good" response is low for cluster A and
  // high for B; the "bad" response is random.
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 0.003);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Eigen::Vector3d> off, rot;
  std::vector<float> good, bad;
  for (int i = 0; i < 200; ++i) {
    const bool in_a = i < 100;
    off.push_back(Eigen::Vector3d(in_a ? 0.05 : -0.05, 0, 0) + Eigen::Vector3d(n(rng), n(rng), n(rng)));
    rot.push_back(Eigen::Vector3d(in_a ? 0.3 : -0.3, 0, 0) + 3 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
    good.push_back(in_a ? u(rng) : 2 + u(rng));
    bad.push_back(3 * u(rng));
  }
  std::vector<float> taus;
  for (int k = 1; k < 30; ++k)
    taus.push_back(k * 0.1f);
  const double reg_o = 1e-6, reg_r = std::pow(M_PI / 180, 2);
  const SplitScore sg = bestThreshold(good, off, rot, taus, 5, reg_o, reg_r);
  const SplitScore sb = bestThreshold(bad, off, rot, taus, 5, reg_o, reg_r);
  EXPECT_EQ(sg.left_count, 100);
  EXPECT_GE(sg.threshold, 1.0f);
  EXPECT_LT(sg.threshold, 2.0f);
  EXPECT_GT(sg.gain, sb.gain + 1.0);
  // A threshold that leaves a child below min_child is never chosen.
  EXPECT_LT(bestThreshold(good, off, rot, {0.0f, 10.0f}, 5, reg_o, reg_r).gain, -1e299);
}

TEST(SplitQuality, RotationLogIsTheRelativeAngleAxis)
{
  const Eigen::Quaternionf m(Eigen::AngleAxisf(0.4f, Eigen::Vector3f::UnitY()));
  const Eigen::Quaternionf q = m * Eigen::Quaternionf(Eigen::AngleAxisf(0.25f, Eigen::Vector3f::UnitZ()));
  const Eigen::Vector3d r = rotationLog(m, q);
  EXPECT_NEAR(r.z(), 0.25, 1e-5);
  EXPECT_NEAR(r.head<2>().norm(), 0.0, 1e-5);
  Eigen::Quaternionf neg = q;
  neg.coeffs() = -q.coeffs();
  EXPECT_NEAR((rotationLog(m, neg) - r).norm(), 0.0, 1e-5);
}

// ---- Patch store, forest training, persistence ---------------------------------------
#include <hocp/ml/forest_io.h>
#include <hocp/ml/hough_forest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

namespace {

// A patch whose members form a flat surface at relative depth z0 across the window,
// with all members in bins [bin0, bin0 + 8).
std::vector<MemberRef> flatPatch(int window, int z0, int bin0, std::mt19937& rng)
{
  std::vector<MemberRef> m;
  std::uniform_int_distribution<int> bin(bin0, bin0 + 7);
  for (int b = -window / 2; b <= window / 2; b += 2)
    for (int a = -window / 2; a <= window / 2; a += 2)
      m.push_back({std::int16_t(a), std::int16_t(b), std::int16_t(z0), std::uint16_t(bin(rng))});
  return m;
}

// Two classes of patches with different shapes (bins) and different labels.
TrainingSet twoClassSet(int per_class, std::uint32_t seed)
{
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0, 0.002f);
  TrainingSet set{PatchStore(64, 4), {}, {}, {}};
  const Eigen::Quaternionf qa(Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitX()));
  const Eigen::Quaternionf qb(Eigen::AngleAxisf(-1.2f, Eigen::Vector3f::UnitY()));
  for (int i = 0; i < 2 * per_class; ++i) {
    const bool a = i % 2 == 0;
    const auto m = flatPatch(20, 0, a ? 0 : 40, rng);
    set.patches.add(m.data(), m.size(), 20);
    set.offsets.push_back((a ? Eigen::Vector3f(0.05f, 0, 0) : Eigen::Vector3f(-0.05f, 0.02f, 0)) +
                          Eigen::Vector3f(n(rng), n(rng), n(rng)));
    set.rotations.push_back(a ? qa : qb);
  }
  return set;
}

// Object patches of twoClassSet() plus background patches of other shapes (bins 16..23
// at another depth), flagged as background.
TrainingSet withBackground(int per_class, int background, std::uint32_t seed)
{
  TrainingSet set = twoClassSet(per_class, seed);
  set.foreground.assign(set.patches.size(), 1);
  std::mt19937 rng(seed + 100);
  for (int i = 0; i < background; ++i) {
    const auto m = flatPatch(20, 3, 16, rng);
    set.patches.add(m.data(), m.size(), 20);
    set.offsets.emplace_back(0.f, 0.f, 0.f); // not read: background has no vote
    set.rotations.push_back(Eigen::Quaternionf::Identity());
    set.foreground.push_back(0);
  }
  return set;
}

// Trains the same forest on one thread and on three and checks that the files are equal.
void expectSameForestForOneAndThreeThreads(const TrainingSet& set, const std::string& tag)
{
  ForestOptions o;
  o.trees = 3;
  o.min_leaf = 4;
  o.threads = 1;
  HoughForest a, b;
  a.train(set, o);
  o.threads = 3;
  b.train(set, o);
  const std::string dir = testing::TempDir();
  saveForest(dir + "/" + tag + "_a.ihf", a, "{}");
  saveForest(dir + "/" + tag + "_b.ihf", b, "{}");
  auto slurp = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  EXPECT_EQ(slurp(dir + "/" + tag + "_a.ihf"), slurp(dir + "/" + tag + "_b.ihf")) << tag;
}

} // namespace

class PatchStoreGrid : public testing::TestWithParam<int> {};

// Grid 4 (cells of ~5 columns) and 32 (about one cell per column; keys need more bits).
INSTANTIATE_TEST_SUITE_P(Grids, PatchStoreGrid, testing::Values(4, 32));

TEST_P(PatchStoreGrid, DepthCheckDropsMembersTheTemplateDoesNotExplain)
{
  std::mt19937 rng(1);
  PatchStore store(64, GetParam());
  const auto t = flatPatch(20, 0, 0, rng);
  const int tid = store.add(t.data(), t.size(), 20);
  EXPECT_EQ(store.memberCount(tid), t.size());
  EXPECT_FLOAT_EQ(store.distance(tid, store, tid, 2.f), 0.f);
  // The same surface plus an occluder in front of one corner (far off in depth): the
  // depth check drops it, so the distance to the template stays small.
  auto s = t;
  for (int b = -10; b <= -6; ++b)
    for (int a = -10; a <= -6; ++a)
      s.push_back({std::int16_t(a), std::int16_t(b), std::int16_t(-9), 50});
  const int sid = store.add(s.data(), s.size(), 20);
  const float with_check = store.distance(sid, store, tid, 2.f);
  // Without a depth tolerance big enough the occluder's counts would remain: compare with
  // the plain histogram distance.
  double plain = 0;
  for (int k = 0; k < 64; ++k)
    plain += std::pow(double(store.histogram(sid)[k]) - store.histogram(tid)[k], 2);
  EXPECT_GT(std::sqrt(plain), 10.0);
  // Only the occluder's slab is dropped; the surface in the same cells is kept.
  EXPECT_FLOAT_EQ(with_check, 0.f);
  // A tolerance wider than the window explains every member in cells the template
  // occupies (with G = 4 it occupies them all): the plain distance. The slab mask is then
  // dilated by 32 or more slabs, which must not shift a 32-bit mask by 32 (a fuzz finding).
  if (GetParam() == 4)
    EXPECT_FLOAT_EQ(store.distance(sid, store, tid, 40.f), float(std::sqrt(plain)));
  // Extra members at the surface's own depth, in columns the template occupies, are kept.
  auto flush = t;
  for (int a = -10; a <= -6; a += 2)
    flush.push_back({std::int16_t(a), -10, 0, 50});
  const int fid = store.add(flush.data(), flush.size(), 20);
  EXPECT_FLOAT_EQ(store.distance(fid, store, tid, 2.f), 3.f); // three counts in bin 50
  // A template with nothing in common is far away.
  const auto other = flatPatch(20, 0, 40, rng);
  const int oid = store.add(other.data(), other.size(), 20);
  EXPECT_GT(store.distance(tid, store, oid, 2.f), 20.f);
}

namespace {
// A patch with one or two surfaces per column (two leave holes in the slab masks), some
// columns empty, bins drawn from a few per depth band as HoCP's log-polar bins would be.
std::vector<MemberRef> layeredPatch(int window, int dims, std::mt19937& rng)
{
  std::vector<MemberRef> m;
  std::uniform_int_distribution<int> depth(-window / 2, window / 2), len(1, 6), coin(0, 3), jitter(0, 2);
  const int half = window / 2;
  for (int b = -half; b <= half; ++b)
    for (int a = -half; a <= half; ++a) {
      if (coin(rng) == 0)
        continue; // an empty column
      const int layers = coin(rng) == 0 ? 2 : 1;
      for (int l = 0; l < layers; ++l) {
        const int z0 = depth(rng), n = len(rng);
        for (int k = 0; k < n; ++k) {
          const int z = z0 + k;
          const int bin = ((std::abs(a) + std::abs(b)) / 4 * 7 + (z + window) / 3 + jitter(rng)) % dims;
          m.push_back({std::int16_t(a), std::int16_t(b), std::int16_t(z), std::uint16_t(bin)});
        }
      }
    }
  return m;
}

// F(S, T) member by member, as the PatchStore file comment defines it.
float referenceDistance(const std::vector<MemberRef>& s, int ws, const std::vector<MemberRef>& t, int wt, int dims,
                        int G, float eps)
{
  const auto cellOf = [G](const MemberRef& m, int w) {
    const int half = w / 2;
    const int ca = std::clamp((m.a + half) * G / (w + 1), 0, G - 1);
    const int cb = std::clamp((m.b + half) * G / (w + 1), 0, G - 1);
    return cb * G + ca;
  };
  const auto slabOf = [](int z, int w) {
    return std::clamp(int(std::floor((double(z) / w + 0.5) * PatchStore::kSlabs)), 0, PatchStore::kSlabs - 1);
  };
  std::vector<std::vector<int>> t_slabs(std::size_t(G) * G);
  std::vector<std::int64_t> diff(dims, 0);
  for (const auto& m : t) {
    t_slabs[cellOf(m, wt)].push_back(slabOf(m.z, wt));
    --diff[m.bin];
  }
  const int k = int(std::ceil(eps * PatchStore::kSlabs / float(wt) - 1e-6f));
  for (const auto& m : s) {
    const int slab = slabOf(m.z, ws);
    bool kept = false;
    for (int ts : t_slabs[cellOf(m, ws)])
      kept = kept || std::abs(ts - slab) <= k;
    if (kept)
      ++diff[m.bin];
  }
  std::int64_t sum = 0;
  for (auto v : diff)
    sum += v * v;
  return float(std::sqrt(double(sum)));
}
} // namespace

TEST_P(PatchStoreGrid, DistanceIsTheMemberByMemberDefinitionAndTheSplitTestAgreesWithIt)
{
  const int dims = 96, G = GetParam();
  std::mt19937 rng(5);
  PatchStore store(dims, G);
  struct Patch {
    std::vector<MemberRef> members;
    int window, id;
  };
  std::vector<Patch> patches;
  // Windows below and above 32 cells: a slab is then more or less than one cell deep.
  for (int window : {9, 20, 31, 47, 64}) {
    Patch p{layeredPatch(window, dims, rng), window, -1};
    p.id = store.add(p.members.data(), p.members.size(), window);
    patches.push_back(std::move(p));
  }
  // Part of a patch: T has at least as much in every bin and explains every member, so the
  // lower bound of the split test is the distance itself (the test must then answer true).
  {
    const Patch& whole = patches[1];
    Patch part{std::vector<MemberRef>(whole.members.begin(), whole.members.begin() + long(whole.members.size() / 2)),
               whole.window, -1};
    part.id = store.add(part.members.data(), part.members.size(), part.window);
    std::vector<std::uint32_t> g(std::size_t(G) * G);
    store.grownSlabs(whole.id, 0.f, g.data());
    const float f = store.distance(part.id, store.histogram(whole.id), g.data());
    EXPECT_GT(f, 0.f);
    EXPECT_TRUE(store.distanceAtMost(part.id, store.histogram(whole.id), g.data(), f));
    patches.push_back(std::move(part));
  }
  std::vector<std::uint32_t> grown(std::size_t(G) * G);
  std::size_t agreed = 0, far = 0;
  for (float eps : {0.5f, 2.f, 5.f})
    for (const Patch& t : patches) {
      store.grownSlabs(t.id, eps, grown.data());
      for (const Patch& s : patches) {
        const float ref = referenceDistance(s.members, s.window, t.members, t.window, dims, G, eps);
        ASSERT_EQ(store.distance(s.id, store, t.id, eps), ref) << "windows " << s.window << ", " << t.window;
        ASSERT_EQ(store.distance(s.id, store.histogram(t.id), grown.data()), ref);
        // The split test at, just below and just above the distance, and far either way.
        for (float tau : {ref, std::nextafter(ref, 0.f), std::nextafter(ref, 1e30f), ref * 0.5f, ref * 2.f + 1.f}) {
          ASSERT_EQ(store.distanceAtMost(s.id, store.histogram(t.id), grown.data(), tau), ref <= tau)
              << "tau " << tau << ", distance " << ref;
          ++agreed;
        }
        far += ref > 0;
      }
    }
  EXPECT_EQ(agreed, 3u * 36u * 5u);
  EXPECT_GT(far, 50u); // the patches differ: the test compares more than zeros
}

namespace {
// The (slab, bin) -> count multiset of every cell of a patch: what distance() reads of it,
// whatever the order of a slab's entries.
std::vector<std::map<std::pair<int, int>, int>> cellContents(const PatchStore& store, int id)
{
  std::vector<std::map<std::pair<int, int>, int>> out(std::size_t(store.grid()) * store.grid());
  const PatchStore::Cell* cells = store.cells(id);
  for (std::size_t c = 0; c < out.size(); ++c)
    for (std::uint32_t e = cells[c].begin; e < cells[c].begin + cells[c].count; ++e)
      out[c][{store.entries()[e].slab, store.entries()[e].bin}] += store.entries()[e].count;
  return out;
}
} // namespace

TEST_P(PatchStoreGrid, ColumnsPackedByLayoutEqualTheSamePatchMemberByMember)
{
  const int dims = 120, G = GetParam();
  std::mt19937 rng(9);
  for (int window : {9, 27, 47}) {
    // A bin table: a bin per (a, b, z), smooth in place as HoCP's log-polar bins are.
    const int half = window / 2, half_z = window + 5, side = 2 * half + 1, Z = 2 * half_z + 1;
    std::vector<std::uint16_t> table(std::size_t(side) * side * Z);
    for (int b = -half; b <= half; ++b)
      for (int a = -half; a <= half; ++a)
        for (int z = -half_z; z <= half_z; ++z)
          table[(std::size_t(b + half) * side + std::size_t(a + half)) * Z + std::size_t(z + half_z)] =
              std::uint16_t(((std::abs(a) + std::abs(b)) / 3 * 11 + (z + half_z) / 4) % dims);
    const auto column = [&](int a, int b) {
      return &table[(std::size_t(b + half) * side + std::size_t(a + half)) * Z + std::size_t(half_z)];
    };
    const PatchLayout layout(G, window, half, half_z, column);
    // Usable while a cell holds at most 64 columns (8 x 8); grid 4 at window 47 does not.
    const bool fits = (window + G) / G <= 8;
    ASSERT_EQ(layout.usable(), fits) << "window " << window;
    if (!fits)
      continue;
    std::uniform_int_distribution<int> depth(-half_z, half_z - 8), len(0, 8), coin(0, 4);
    PatchStore by_columns(dims, G), by_members(dims, G);
    for (int patch = 0; patch < 4; ++patch) {
      std::vector<ColumnSpan> spans;
      std::vector<ColumnRun> runs;
      for (int b = -half; b <= half; ++b)
        for (int a = -half; a <= half; ++a)
          // No, one or two surfaces: the second behind the first (HoCP's runs of a column
          // never overlap; each member is a lattice point).
          for (int layer = coin(rng) == 0 ? 0 : coin(rng) == 0 ? 2 : 1, z = depth(rng) - 9; layer > 0; --layer) {
            const int z0 = std::max(z + 1, depth(rng)), n = std::min(len(rng), half_z - z0 + 1);
            if (z0 > half_z || n <= 0)
              break;
            const ColumnSpan s{std::int16_t(a), std::int16_t(b), std::int16_t(z0), std::uint16_t(n)};
            spans.push_back(s);
            runs.push_back({s.a, s.b, s.z0, s.len, column(a, b) + s.z0});
            z = z0 + n;
          }
      const int x = by_columns.addColumns(layout, spans.data(), spans.size());
      const int y = by_members.addRuns(runs.data(), runs.size(), window);
      ASSERT_EQ(by_columns.memberCount(x), by_members.memberCount(y));
      EXPECT_GT(by_columns.memberCount(x), 100u);
      for (int k = 0; k < dims; ++k)
        ASSERT_EQ(by_columns.histogram(x)[k], by_members.histogram(y)[k]) << "bin " << k;
      for (int c = 0; c < G * G; ++c)
        ASSERT_EQ(by_columns.cells(x)[c].slabs, by_members.cells(y)[c].slabs) << "cell " << c;
      EXPECT_EQ(cellContents(by_columns, x), cellContents(by_members, y)) << "window " << window;
    }
    // A column outside the layout is refused, naming it; the store is unchanged.
    const std::size_t before = by_columns.size();
    const ColumnSpan outside{std::int16_t(half + 1), 0, 0, 1};
    try {
      by_columns.addColumns(layout, &outside, 1);
      ADD_FAILURE() << "a column outside the layout was accepted";
    }
    catch (const hocp::Error& e) {
      EXPECT_NE(std::string(e.what()).find("outside the layout"), std::string::npos) << e.what();
    }
    const ColumnSpan too_deep{0, 0, std::int16_t(half_z - 2), 5};
    EXPECT_THROW(by_columns.addColumns(layout, &too_deep, 1), hocp::Error);
    EXPECT_EQ(by_columns.size(), before);
    // After a refusal the next patch still packs right (no marks were left behind).
    const ColumnSpan one{0, 0, 0, 3};
    const int z = by_columns.addColumns(layout, &one, 1);
    EXPECT_EQ(by_columns.memberCount(z), 3u);
  }
}

TEST(PatchLayout, AGridTooCoarseForTheWindowIsUnusableAndRefused)
{
  std::vector<std::uint16_t> bins(64, 0);
  // Grid 1 puts all 11 x 11 columns of a window of 11 in one cell: over 64.
  const PatchLayout coarse(1, 11, 5, 0, [&](int, int) { return bins.data(); });
  EXPECT_FALSE(coarse.usable());
  PatchStore store(8, 1);
  const ColumnSpan one{0, 0, 0, 1};
  EXPECT_THROW(store.addColumns(coarse, &one, 1), hocp::Error);
  // A layout for another grid is refused too.
  const PatchLayout fine(4, 11, 5, 0, [&](int, int) { return bins.data(); });
  EXPECT_TRUE(fine.usable());
  EXPECT_THROW(store.addColumns(fine, &one, 1), hocp::Error);
  // A bin beyond the store's d is refused.
  std::vector<std::uint16_t> big(64, 9);
  const PatchLayout wide(1, 3, 1, 0, [&](int, int) { return big.data(); });
  EXPECT_THROW(store.addColumns(wide, &one, 1), hocp::Error);
}

TEST(HoughForest, ProgressCountsEveryTreesSamplesUpToTheTotal)
{
  const TrainingSet set = twoClassSet(100, 7);
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 5;
  o.templates = 10;
  o.threads = 2;
  std::vector<TreeProgress> last(2);
  std::vector<int> reports(2, 0);
  HoughForest forest;
  forest.train(set, o, [&](const TreeProgress& p) {
    ASSERT_GE(p.tree, 0);
    ASSERT_LT(p.tree, 2);
    EXPECT_GE(p.settled, last[std::size_t(p.tree)].settled) << "progress never goes back";
    EXPECT_LE(p.settled, p.samples);
    last[std::size_t(p.tree)] = p;
    ++reports[std::size_t(p.tree)];
  });
  for (int t = 0; t < 2; ++t) {
    EXPECT_GT(reports[std::size_t(t)], 0);
    // Every sample of the tree's subset ends in a leaf: the last report is the total.
    EXPECT_EQ(last[std::size_t(t)].settled, last[std::size_t(t)].samples);
    EXPECT_EQ(last[std::size_t(t)].samples, std::size_t(o.subset_fraction * double(set.patches.size())));
    EXPECT_EQ(last[std::size_t(t)].nodes, forest.trees()[std::size_t(t)].nodes.size());
  }
}

TEST(HoughForest, TrainsSeparatingSplitsAndLeavesVoteForTheirClass)
{
  const TrainingSet set = twoClassSet(100, 7);
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 5;
  o.templates = 10;
  o.threads = 1;
  HoughForest forest;
  forest.train(set, o);
  ASSERT_EQ(forest.trees().size(), 2u);
  std::vector<const Leaf*> leaves;
  int right_class = 0, total = 0;
  for (int id = 0; id < int(set.patches.size()); ++id) {
    forest.leaves(set.patches, id, leaves);
    ASSERT_EQ(leaves.size(), 2u);
    for (const Leaf* l : leaves)
      for (const Vote& v : l->votes) {
        ++total;
        right_class += (v.offset.x() > 0) == (set.offsets[id].x() > 0);
      }
  }
  EXPECT_GT(double(right_class) / total, 0.99);
}

TEST(HoughForest, SameSeedSameForestWhateverTheThreadCount)
{
  expectSameForestForOneAndThreeThreads(twoClassSet(80, 9), "clean");
}

TEST(ForestIo, RoundTripIsBitExactAndDamageIsRefused)
{
  const TrainingSet set = twoClassSet(60, 3);
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 4;
  HoughForest forest;
  forest.train(set, o);
  const std::string path = testing::TempDir() + "/round.ihf";
  const std::string header = R"({"model":"toy","diameter":0.1})";
  saveForest(path, forest, header);
  HoughForest back;
  EXPECT_EQ(loadForest(path, back), header);
  const std::string again = testing::TempDir() + "/round2.ihf";
  saveForest(again, back, header);
  std::ifstream f1(path, std::ios::binary), f2(again, std::ios::binary);
  const std::string b1((std::istreambuf_iterator<char>(f1)), std::istreambuf_iterator<char>());
  const std::string b2((std::istreambuf_iterator<char>(f2)), std::istreambuf_iterator<char>());
  ASSERT_EQ(b1, b2);
  // Same predictions after the round trip.
  std::vector<const Leaf*> la, lb;
  for (int id = 0; id < int(set.patches.size()); id += 7) {
    forest.leaves(set.patches, id, la);
    back.leaves(set.patches, id, lb);
    for (std::size_t k = 0; k < la.size(); ++k)
      EXPECT_EQ(la[k]->votes.size(), lb[k]->votes.size());
  }

  auto refused = [&](const std::string& bytes, const std::string& expect) {
    HoughForest f;
    hocp::test::expectErrorMentioning([&] { loadForestFromBytes(bytes, "damaged.ihf", f); }, {expect, "damaged.ihf"});
  };
  refused("", "truncated");
  refused("PK\x03\x04 this is a zip file, not a forest", "bad magic");
  // Truncated anywhere: every prefix is refused.
  for (std::size_t n = 0; n < b1.size(); n += std::max<std::size_t>(1, b1.size() / 97))
    refused(b1.substr(0, n), "");
  // A flipped byte anywhere in the payload fails the checksum.
  for (std::size_t pos = 20; pos < b1.size() - 8; pos += std::max<std::size_t>(1, b1.size() / 53)) {
    std::string d = b1;
    d[pos] ^= 0x5a;
    refused(d, "checksum");
  }
  // A version from the future.
  std::string future = b1;
  future[8] = 99;
  refused(future, "newer");
  EXPECT_THROW(loadForest("/nonexistent/forest.ihf", back), hocp::Error);
}

TEST(HoughForest, BackgroundPatchesReachLeavesOfLowForegroundProbability)
{
  const TrainingSet set = withBackground(60, 120, 21);
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 4;
  o.threads = 1;
  HoughForest forest;
  forest.train(set, o);
  EXPECT_TRUE(forest.knowsBackground());
  // Unseen patches of each kind.
  const TrainingSet probe = withBackground(20, 40, 77);
  std::vector<const Leaf*> leaves;
  double object = 0, clutter = 0;
  int n_object = 0, n_clutter = 0;
  for (int id = 0; id < int(probe.patches.size()); ++id) {
    forest.leaves(probe.patches, id, leaves);
    const double p = HoughForest::foregroundProbability(leaves);
    (probe.isForeground(id) ? object : clutter) += p;
    ++(probe.isForeground(id) ? n_object : n_clutter);
  }
  EXPECT_GT(object / n_object, 0.9);
  EXPECT_LT(clutter / n_clutter, 0.1);
  // Leaves hold the votes of object patches only: each tree's votes are at most the
  // object patches of its subset, and no vote carries a background label (offset 0).
  for (const Tree& tree : forest.trees()) {
    std::size_t votes = 0;
    for (const Leaf& leaf : tree.leaves) {
      votes += leaf.votes.size();
      for (const Vote& v : leaf.votes)
        EXPECT_GT(v.offset.norm(), 0.02f);
      EXPECT_TRUE(leaf.foreground >= 0.f && leaf.foreground <= 1.f);
    }
    EXPECT_GT(votes, 0u);
    EXPECT_LE(votes, std::size_t(120));
  }
}

TEST(HoughForest, WithBackgroundSameSeedSameForestWhateverTheThreadCount)
{
  expectSameForestForOneAndThreeThreads(withBackground(50, 80, 5), "background");
}

TEST(HoughForest, ForegroundFlagsOfAnotherLengthOrNoObjectAreRefused)
{
  TrainingSet set = withBackground(10, 10, 1);
  set.foreground.pop_back();
  HoughForest forest;
  hocp::test::expectErrorMentioning([&] { forest.train(set, ForestOptions{}); }, {"foreground flags"});
  set.foreground.assign(set.patches.size(), 0);
  hocp::test::expectErrorMentioning([&] { forest.train(set, ForestOptions{}); }, {"every patch is background"});
}

TEST(ForestIo, AForestWithBackgroundIsVersion2AndOneWithoutStaysVersion1)
{
  auto versionOf = [](const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    const std::string b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    std::uint32_t v = 0;
    std::memcpy(&v, b.data() + 8, 4);
    return v;
  };
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 4;
  HoughForest clean, cluttered;
  clean.train(twoClassSet(40, 2), o);
  cluttered.train(withBackground(40, 60, 2), o);
  const std::string dir = testing::TempDir();
  saveForest(dir + "/v1.ihf", clean, "{}");
  saveForest(dir + "/v2.ihf", cluttered, "{}");
  EXPECT_EQ(versionOf(dir + "/v1.ihf"), 1u);
  EXPECT_EQ(versionOf(dir + "/v2.ihf"), 2u);
  HoughForest back;
  loadForest(dir + "/v2.ihf", back);
  ASSERT_EQ(back.trees().size(), cluttered.trees().size());
  for (std::size_t t = 0; t < back.trees().size(); ++t) {
    ASSERT_EQ(back.trees()[t].leaves.size(), cluttered.trees()[t].leaves.size());
    for (std::size_t l = 0; l < back.trees()[t].leaves.size(); ++l)
      EXPECT_EQ(back.trees()[t].leaves[l].foreground, cluttered.trees()[t].leaves[l].foreground);
  }
  EXPECT_TRUE(back.knowsBackground());
}

TEST(HoughForest, QueryPatchesOfAnotherSizeAreRefused)
{
  const TrainingSet set = twoClassSet(40, 5);
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 4;
  HoughForest forest;
  forest.train(set, o);
  std::mt19937 rng(2);
  std::vector<const Leaf*> leaves;
  for (const auto& [dims, grid] : {std::pair{128, 4}, std::pair{64, 8}, std::pair{32, 2}}) {
    PatchStore query(dims, grid); // the forest's templates are d = 64, grid 4
    const auto m = flatPatch(20, 0, 0, rng);
    const int id = query.add(m.data(), m.size(), 20);
    hocp::test::expectErrorMentioning(
        [&] { forest.leaves(query, id, leaves); },
        {"d = " + std::to_string(dims) + ", grid " + std::to_string(grid), "d = 64, grid 4"});
  }
  // A patch id the query store does not hold.
  EXPECT_THROW(forest.leaves(set.patches, int(set.patches.size()), leaves), hocp::Error);
  EXPECT_THROW(forest.leaves(set.patches, -1, leaves), hocp::Error);
  forest.leaves(set.patches, 0, leaves); // the right size still works
  EXPECT_EQ(leaves.size(), 2u);
}

namespace {
// Forest payload writer for hand-made files (layout in ml/forest_io.h).
struct PayloadWriter {
  std::string bytes;
  template <typename T>
  PayloadWriter& put(T v)
  {
    bytes.append(reinterpret_cast<const char*>(&v), sizeof v);
    return *this;
  }
  PayloadWriter& text(const std::string& s)
  {
    put(std::uint32_t(s.size()));
    bytes += s;
    return *this;
  }
};

// Refused with a hocp::Error naming the file and containing one of `expect`.
void expectRefused(const std::string& file_bytes, std::initializer_list<const char*> expect, const std::string& what)
{
  HoughForest f;
  try {
    loadForestFromBytes(file_bytes, "damaged.ihf", f);
    ADD_FAILURE() << "accepted: " << what;
  }
  catch (const hocp::Error& e) {
    const std::string msg = e.what();
    bool found = false;
    for (const char* x : expect)
      found = found || msg.find(x) != std::string::npos;
    EXPECT_TRUE(found) << what << ": " << msg;
    EXPECT_NE(msg.find("damaged.ihf"), std::string::npos) << msg;
  }
}

// Byte offsets of every section boundary of a forest payload: after each count, string,
// template, node list, leaf and vote (the reader's own walk over the documented layout).
std::vector<std::size_t> sectionBoundaries(const std::string& p, std::uint32_t version = 1)
{
  std::size_t pos = 0;
  std::vector<std::size_t> at;
  auto u32 = [&] {
    std::uint32_t v;
    std::memcpy(&v, p.data() + pos, 4);
    pos += 4;
    at.push_back(pos);
    return v;
  };
  auto skip = [&](std::size_t n) {
    pos += n;
    at.push_back(pos);
  };
  skip(u32()); // header
  skip(u32()); // blob
  const auto dims = u32();
  const auto grid = u32();
  skip(4); // eps
  const auto n_templates = u32();
  for (std::uint32_t k = 0; k < n_templates; ++k)
    skip(4 + std::size_t(dims) * 2 + std::size_t(grid) * grid * 4);
  const auto n_trees = u32();
  for (std::uint32_t t = 0; t < n_trees; ++t) {
    skip(4); // depth
    skip(std::size_t(u32()) * 20);
    const auto n_leaves = u32();
    for (std::uint32_t l = 0; l < n_leaves; ++l) {
      skip(4); // weight
      if (version >= 2)
        skip(4); // foreground probability
      const auto n_votes = u32();
      for (std::uint32_t v = 0; v < n_votes; ++v)
        skip(28);
    }
  }
  return at;
}
} // namespace

TEST(ForestIo, HugeCountsAreRefusedBeforeAllocating)
{
  const std::uint32_t huge = 0xFFFFFFFFu;
  // Bytes after the huge count: enough for the sections before it to pass their own size
  // checks, far too few for the count.
  const std::string pad(64, '\0');
  auto start = [] { // header, blob, d = 8, grid 1, eps 2
    PayloadWriter w;
    w.text("{}").text("").put(std::uint32_t(8)).put(std::uint32_t(1)).put(2.f);
    return w;
  };
  auto node = [](PayloadWriter& w, int left, int right, int tmpl, int leaf) {
    w.put(std::int32_t(left)).put(std::int32_t(right)).put(std::int32_t(tmpl)).put(0.f).put(std::int32_t(leaf));
  };
  // A well-formed file of the same shape loads: the hand-made layout is the real one.
  {
    PayloadWriter w = start();
    w.put(std::uint32_t(0)).put(std::uint32_t(1)).put(std::int32_t(0)).put(std::uint32_t(1));
    node(w, -1, -1, -1, 0);
    w.put(std::uint32_t(1)).put(1.f).put(std::uint32_t(1));
    for (float x : {0.01f, 0.f, 0.f, 0.f, 0.f, 0.f, 1.f})
      w.put(x);
    HoughForest f;
    loadForestFromBytes(frameForestPayload(w.bytes, 1), "good.ihf", f);
    ASSERT_EQ(f.trees().size(), 1u);
    ASSERT_EQ(f.trees()[0].leaves.size(), 1u);
    EXPECT_EQ(f.trees()[0].leaves[0].votes.size(), 1u);
  }
  {
    PayloadWriter w;
    w.put(huge);
    expectRefused(frameForestPayload(w.bytes + pad, 1),
                  {"the header claims 4294967295 entries, more than the file holds"}, "a header of 4 GB");
  }
  {
    PayloadWriter w = start();
    w.put(huge);
    expectRefused(frameForestPayload(w.bytes + pad, 1), {"templates claims 4294967295"}, "4G templates");
  }
  {
    PayloadWriter w = start();
    w.put(std::uint32_t(0)).put(huge);
    expectRefused(frameForestPayload(w.bytes + pad, 1), {"trees claims 4294967295"}, "4G trees");
  }
  {
    PayloadWriter w = start();
    w.put(std::uint32_t(0)).put(std::uint32_t(1)).put(std::int32_t(0)).put(huge);
    expectRefused(frameForestPayload(w.bytes + pad, 1), {"nodes claims 4294967295"}, "4G nodes");
  }
  {
    PayloadWriter w = start();
    w.put(std::uint32_t(0)).put(std::uint32_t(1)).put(std::int32_t(0)).put(std::uint32_t(1));
    node(w, -1, -1, -1, 0);
    w.put(huge);
    expectRefused(frameForestPayload(w.bytes + pad, 1), {"leaves claims 4294967295"}, "4G leaves");
  }
  {
    PayloadWriter w = start();
    w.put(std::uint32_t(0)).put(std::uint32_t(1)).put(std::int32_t(0)).put(std::uint32_t(1));
    node(w, -1, -1, -1, 0);
    w.put(std::uint32_t(1)).put(1.f).put(huge);
    expectRefused(frameForestPayload(w.bytes + pad, 1), {"votes claims 4294967295"}, "4G votes");
  }
}

TEST(ForestIo, TruncationAtEverySectionBoundaryIsRefused)
{
  const TrainingSet set = twoClassSet(40, 11);
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 6;
  HoughForest forest;
  forest.train(set, o);
  const std::string path = testing::TempDir() + "/sections.ihf";
  saveForest(path, forest, R"({"model":"toy"})", "blob bytes");
  std::ifstream in(path, std::ios::binary);
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t frame = 8 + 4 + 8;
  ASSERT_GT(file.size(), frame + 8);
  const std::string payload = file.substr(frame, file.size() - frame - 8);
  ASSERT_EQ(frameForestPayload(payload, 1), file) << "re-framing the payload gives the file back";
  const auto cuts = sectionBoundaries(payload);
  ASSERT_EQ(cuts.back(), payload.size()) << "the walk covers the whole payload";
  ASSERT_GT(cuts.size(), 20u);
  // Each cut (at a boundary, and one byte either side) is re-framed so that it passes
  // the checksum and reaches the section readers.
  for (std::size_t c : cuts)
    for (std::size_t n : {c - 1, c, c + 1}) {
      if (n >= payload.size())
        continue;
      expectRefused(frameForestPayload(payload.substr(0, n), 1), {"truncated", "more than the file holds"},
                    "payload cut at byte " + std::to_string(n) + " of " + std::to_string(payload.size()));
    }
  expectRefused(frameForestPayload(payload + '\0', 1), {"unexpected bytes after the last tree"}, "one byte too many");
  HoughForest back;
  EXPECT_EQ(loadForestFromBytes(frameForestPayload(payload, 1), "whole.ihf", back), R"({"model":"toy"})");
}

TEST(ForestIo, DamagedVersion2FilesAreRefused)
{
  const TrainingSet set = withBackground(40, 60, 13);
  ForestOptions o;
  o.trees = 2;
  o.min_leaf = 6;
  HoughForest forest;
  forest.train(set, o);
  ASSERT_TRUE(forest.knowsBackground());
  const std::string path = testing::TempDir() + "/sections_v2.ihf";
  saveForest(path, forest, R"({"model":"toy"})", "blob bytes");
  std::ifstream in(path, std::ios::binary);
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t frame = 8 + 4 + 8;
  const std::string payload = file.substr(frame, file.size() - frame - 8);
  ASSERT_EQ(frameForestPayload(payload, 2), file) << "re-framing the payload gives the file back";
  const auto cuts = sectionBoundaries(payload, 2);
  ASSERT_EQ(cuts.back(), payload.size()) << "the walk covers the whole version-2 payload";
  for (std::size_t c : cuts)
    for (std::size_t n : {c - 1, c, c + 1}) {
      if (n >= payload.size())
        continue;
      expectRefused(frameForestPayload(payload.substr(0, n), 2), {"truncated", "more than the file holds"},
                    "payload cut at byte " + std::to_string(n) + " of " + std::to_string(payload.size()));
    }
  // Read as version 1 the leaves are misaligned: refused, never loaded as something else.
  expectRefused(frameForestPayload(payload, 1),
                {"truncated", "more than the file holds", "unexpected bytes", "invalid", "missing"},
                "a version-2 payload framed as version 1");
  // A foreground probability outside [0, 1]: the first leaf of tree 0 is written as its
  // weight, foreground and vote count; find those bytes and set the probability to 2.
  {
    const Leaf& leaf = forest.trees()[0].leaves[0];
    const std::uint32_t votes = std::uint32_t(leaf.votes.size());
    std::string pattern(12, '\0');
    std::memcpy(&pattern[0], &leaf.weight, 4);
    std::memcpy(&pattern[4], &leaf.foreground, 4);
    std::memcpy(&pattern[8], &votes, 4);
    std::string bad = payload;
    const std::size_t at = bad.find(pattern);
    ASSERT_NE(at, std::string::npos) << "the first leaf's bytes are where the layout says";
    const float two = 2.f;
    std::memcpy(&bad[at + 4], &two, 4);
    expectRefused(frameForestPayload(bad, 2), {"foreground probability"}, "a probability of 2");
  }
  HoughForest back;
  EXPECT_EQ(loadForestFromBytes(frameForestPayload(payload, 2), "whole.ihf", back), R"({"model":"toy"})");
}
