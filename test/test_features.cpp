// Tests of the HoCP features: the implicit B-spline (both solvers), normalisation and scale
// space, the active lattice, patches, the histogram (hand-computed bins, fast path against
// the reference formula), invariances, error paths, and pcl::HoCPEstimation with its
// registered descriptor types (PCD round trip, KdTreeFLANN).
#include <hocp/features/hocp.h>
#include <hocp/features/hocp_estimation.h>
#include <hocp/features/ibs.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/rasterizer.h>

#include "test_util.h"

#include <pcl/common/point_tests.h> // pcl::isFinite
#include <pcl/common/io.h>
#include <pcl/io/pcd_io.h>
#include <pcl/kdtree/impl/kdtree_flann.hpp>
#include <pcl/kdtree/kdtree_flann.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <functional>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <random>

using namespace hocp;

namespace {

const float kNaN = std::numeric_limits<float>::quiet_NaN();

Pose makePose(const Eigen::Vector3d& axis, double angle, const Eigen::Vector3d& t)
{
  Pose T = Pose::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

std::vector<Eigen::Vector3f> renderPoints(const Mesh& mesh, const Pose& pose,
                                          const Intrinsics& K = Intrinsics::linemod())
{
  const DepthRenderer r(K);
  return depthToPoints(r.render(mesh, pose), K);
}

// A non-symmetric compound solid (box, cylinder and sphere), ~0.2 m across.
Mesh compoundObject()
{
  Mesh m = makeBox(Eigen::Vector3f(0.12f, 0.08f, 0.06f));
  Mesh c = makeCylinder(0.025f, 0.10f);
  c.transform(Eigen::Affine3f(Eigen::Translation3f(0.07f, 0.0f, 0.03f)));
  m.append(c);
  Mesh s = makeUVSphere(0.03f);
  s.transform(Eigen::Affine3f(Eigen::Translation3f(-0.05f, 0.04f, 0.03f)));
  m.append(s);
  return m;
}

PointsView organizedView(const std::vector<Eigen::Vector3f>& pts, const Intrinsics& K = Intrinsics::linemod())
{
  return PointsView::of(pts, K.width, K.height);
}

double percentile(std::vector<double> v, double q)
{
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(q * double(v.size())))];
}

double l2(const float* a, const float* b, int d)
{
  double s = 0;
  for (int i = 0; i < d; ++i)
    s += double(a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s);
}

// ---- the implicit surface ----------------------------------------------------------------

struct SurfaceCase {
  std::vector<Eigen::Vector3f> points;                    // organized, camera frame
  std::vector<Eigen::Vector3d> held_out;                  // true surface points not in the data
  std::vector<Eigen::Vector3d> held_out_normal;           // true normals, towards the camera
  std::function<double(const Eigen::Vector3d&)> distance; // unsigned distance to the true surface (m)
};

SurfaceCase sphereCase()
{
  SurfaceCase sc;
  const double R = 0.05;
  const Eigen::Vector3d c(0.01, -0.005, 0.70);
  sc.points = renderPoints(makeUVSphere(float(R), 48, 96), makePose(Eigen::Vector3d::UnitX(), 0.0, c));
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  while (sc.held_out.size() < 300) {
    Eigen::Vector3d n(g(rng), g(rng), g(rng));
    n.normalize();
    const Eigen::Vector3d p = c + R * n;
    if (n.dot(-p.normalized()) < 0.4)
      continue; // clearly visible from the camera
    sc.held_out.push_back(p);
    sc.held_out_normal.push_back(n);
  }
  sc.distance = [c, R](const Eigen::Vector3d& p) { return std::abs((p - c).norm() - R); };
  return sc;
}

SurfaceCase planeCase()
{
  SurfaceCase sc;
  const Pose pose = makePose(Eigen::Vector3d(1, 0.4, 0), 0.5, Eigen::Vector3d(0.0, 0.01, 0.72));
  sc.points = renderPoints(makePlane(0.12f, 0.10f), pose);
  Eigen::Vector3d n = pose.linear() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d o = pose.translation();
  if (n.dot(o) > 0)
    n = -n;
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> ux(-0.05, 0.05), uy(-0.04, 0.04);
  for (int k = 0; k < 300; ++k) {
    sc.held_out.push_back(pose * Eigen::Vector3d(ux(rng), uy(rng), 0.0));
    sc.held_out_normal.push_back(n);
  }
  sc.distance = [n, o](const Eigen::Vector3d& p) { return std::abs(n.dot(p - o)); };
  return sc;
}

enum class Solver { LeastSquares, Multilevel };

void checkImplicitSurface(const SurfaceCase& sc, Solver solver, const char* name)
{
  NormalizationOptions no;
  no.N = 40;
  no.depth_gate = false;
  const PointsView view = organizedView(sc.points);
  NormalizedCloud cloud;
  normalize(view, no, cloud);
  ActiveLattice A;
  A.build(cloud.u, no.N);
  std::vector<Eigen::Vector3f> normals;
  estimateOrganizedNormals(view, cloud, normals);
  const FitResult fit =
      solver == Solver::LeastSquares ? fitLeastSquares(A, cloud.u, normals) : fitMultilevel(A, cloud.u, normals);
  ASSERT_EQ(fit.weights.size(), A.size());
  const double cell = cloud.norm.cellSize();
  std::printf("[%s %s] points %zu active %zu constraints %zu: rms %.4f cells, surface rms %.4f, "
              "iterations %d, %.3f s\n",
              name, solver == Solver::LeastSquares ? "lscg" : "mba", cloud.u.size(), A.size(), fit.constraints,
              fit.rms_error, fit.surface_rms, fit.iterations, fit.seconds);

  // f ~ 0 at held-out surface points, f > 0 on the sensor side, f < 0 behind (0.75 cell).
  std::vector<double> on, out, in;
  for (std::size_t k = 0; k < sc.held_out.size(); ++k) {
    const Eigen::Vector3d u = cloud.norm.toLattice(sc.held_out[k]);
    if (!fullySupported(A, u))
      continue;
    const Eigen::Vector3d du = sc.held_out_normal[k] * 0.75;
    on.push_back(std::abs(evaluateIBS(A, fit.weights, u)));
    out.push_back(evaluateIBS(A, fit.weights, u + du));
    in.push_back(evaluateIBS(A, fit.weights, u - du));
  }
  ASSERT_GT(on.size(), 150u) << "held-out points should lie where f is supported";
  const double on_med = percentile(on, 0.5), on_90 = percentile(on, 0.9);
  std::size_t sign_ok = 0;
  for (std::size_t k = 0; k < out.size(); ++k)
    sign_ok += (out[k] > 0 && in[k] < 0);
  std::printf("[%s] held-out |f|: median %.3f, 90%% %.3f cells; sign correct %zu / %zu; "
              "f(+0.75) median %.3f, f(-0.75) median %.3f\n",
              name, on_med, on_90, sign_ok, out.size(), percentile(out, 0.5), percentile(in, 0.5));
  EXPECT_LT(on_med, 0.1);
  EXPECT_LT(on_90, 0.25);
  EXPECT_GE(double(sign_ok), 0.95 * double(out.size()));
  // f approximates a signed distance: +-0.75 cell away it is about +-0.75.
  EXPECT_NEAR(percentile(out, 0.5), 0.75, 0.3);
  EXPECT_NEAR(percentile(in, 0.5), -0.75, 0.3);

  // The zero set lies on the true surface.
  const std::vector<Eigen::Vector3f> zs = extractZeroSet(A, fit.weights);
  ASSERT_GT(zs.size(), 200u);
  std::vector<double> dist;
  for (const Eigen::Vector3f& z : zs)
    dist.push_back(sc.distance(cloud.norm.fromLattice(z.cast<double>())) / cell);
  std::printf("[%s] zero set: %zu points, distance to the true surface median %.3f, 95%% %.3f cells\n", name, zs.size(),
              percentile(dist, 0.5), percentile(dist, 0.95));
  EXPECT_LT(percentile(dist, 0.5), 0.2);
  EXPECT_LT(percentile(dist, 0.95), 0.6);
}

// One table names each descriptor choice for the .ihf header, hocp_train and setIhfOption():
// every value's name reads back to it, the older solver names still read, and an unknown
// name is refused with the names there are.
TEST(HoCP, EveryChoiceNameReadsBackAndUnknownNamesListTheChoices)
{
  for (WindowMode v : {WindowMode::Fixed, WindowMode::PaperLiteral})
    EXPECT_EQ(choiceNamed<WindowMode>(choiceName(v), "w"), v);
  for (DepthRange v : {DepthRange::Cube, DepthRange::Column})
    EXPECT_EQ(choiceNamed<DepthRange>(choiceName(v), "r"), v);
  for (RMaxMode v : {RMaxMode::Fixed, RMaxMode::FarthestMember})
    EXPECT_EQ(choiceNamed<RMaxMode>(choiceName(v), "m"), v);
  for (HistogramWeighting v : {HistogramWeighting::Count, HistogramWeighting::AbsWeight})
    EXPECT_EQ(choiceNamed<HistogramWeighting>(choiceName(v), "h"), v);
  for (WeightSolver v : {WeightSolver::Multilevel, WeightSolver::LeastSquares})
    EXPECT_EQ(choiceNamed<WeightSolver>(choiceName(v), "s"), v);
  EXPECT_STREQ(choiceName(WeightSolver::LeastSquares), "least_squares") << "the header's name is written";
  EXPECT_EQ(choiceNamed<WeightSolver>("exact", "s"), WeightSolver::LeastSquares);
  EXPECT_EQ(choiceNamed<WeightSolver>("fast", "s"), WeightSolver::Multilevel);
  EXPECT_EQ(choiceNames<WindowMode>("|"), "fixed|paper");
  hocp::test::expectErrorMentioning([] { choiceNamed<DepthRange>("slab", "--depth-range"); },
                                    {"--depth-range is 'slab'", "not one of cube, column"});
}

TEST(ImplicitSurface, SphereLeastSquares) { checkImplicitSurface(sphereCase(), Solver::LeastSquares, "sphere"); }
TEST(ImplicitSurface, SphereMultilevel) { checkImplicitSurface(sphereCase(), Solver::Multilevel, "sphere"); }
TEST(ImplicitSurface, PlaneLeastSquares) { checkImplicitSurface(planeCase(), Solver::LeastSquares, "plane"); }
TEST(ImplicitSurface, PlaneMultilevel) { checkImplicitSurface(planeCase(), Solver::Multilevel, "plane"); }

TEST(ImplicitSurface, BasisIsPartitionOfUnity)
{
  for (double t : {0.0, 0.13, 0.5, 0.77, 0.999}) {
    double b[4];
    bsplineWeights(t, b);
    EXPECT_NEAR(b[0] + b[1] + b[2] + b[3], 1.0, 1e-12);
    EXPECT_NEAR(b[0], bsplineBasis(t + 1), 1e-12);
    EXPECT_NEAR(b[1], bsplineBasis(t), 1e-12);
    EXPECT_NEAR(b[2], bsplineBasis(t - 1), 1e-12);
    EXPECT_NEAR(b[3], bsplineBasis(t - 2), 1e-12);
  }
  EXPECT_EQ(bsplineBasis(2.0), 0.0);
  EXPECT_NEAR(bsplineBasis(0.0), 4.0 / 6.0, 1e-15);
}

TEST(ImplicitSurface, LeastSquaresWarmStartFromMultilevel)
{
  const SurfaceCase sc = sphereCase();
  NormalizationOptions no;
  no.N = 30;
  no.depth_gate = false;
  const PointsView view = organizedView(sc.points);
  NormalizedCloud cloud;
  normalize(view, no, cloud);
  ActiveLattice A;
  A.build(cloud.u, no.N);
  std::vector<Eigen::Vector3f> normals;
  estimateOrganizedNormals(view, cloud, normals);
  const FitResult m = fitMultilevel(A, cloud.u, normals);
  FitOptions o;
  o.initial_guess = &m.weights;
  const FitResult warm = fitLeastSquares(A, cloud.u, normals, o);
  const FitResult cold = fitLeastSquares(A, cloud.u, normals);
  std::printf("lscg iterations cold %d, warm from mba %d; rms cold %.4f warm %.4f mba %.4f\n", cold.iterations,
              warm.iterations, cold.rms_error, warm.rms_error, m.rms_error);
  EXPECT_NEAR(warm.rms_error, cold.rms_error, 0.2 * cold.rms_error + 1e-3);
}

// ---- normalisation, lattice, scale space ---------------------------------------------------

TEST(Normalization, UnitCubeAndDrops)
{
  // Points on a segment of length 1 m (dyadic coordinates): alpha = 1, mean in the middle.
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i <= 8; ++i)
    pts.emplace_back(0.125f * float(i), 0.0f, 1.0f);
  NormalizationOptions no;
  no.N = 8;
  no.depth_gate = false;
  NormalizedCloud c;
  normalize(PointsView::of(pts), no, c);
  EXPECT_DOUBLE_EQ(c.norm.alpha, 1.0);
  EXPECT_DOUBLE_EQ(c.norm.centre.x(), 0.5);
  // x_N = x - 0.5 + 0.5 = x in [0, 1]: the last point (x_N = 1) is outside [0, 1).
  EXPECT_EQ(c.n_dropped, 1u);
  EXPECT_EQ(c.u.size(), 8u);
  EXPECT_FLOAT_EQ(c.u[3].x(), 3.0f);
  EXPECT_FLOAT_EQ(c.u[3].y(), 4.0f);
  EXPECT_NEAR(c.norm.toLattice(pts[5].cast<double>()).x(), 5.0, 1e-12);
  EXPECT_NEAR(c.norm.fromLattice(Eigen::Vector3d(5, 4, 4)).x(), 0.625, 1e-12);
  EXPECT_DOUBLE_EQ(c.norm.cellSize(), 0.125);
  // Scale 2 halves everything around the centre of the cube; nothing is dropped.
  no.scale = 2.0;
  normalize(PointsView::of(pts), no, c);
  EXPECT_EQ(c.n_dropped, 0u);
  EXPECT_FLOAT_EQ(c.u[8].x(), 6.0f);
  EXPECT_NEAR(c.extent.x(), 0.5, 1e-12);
  // Bounding-box middle differs from the mean for a skewed set.
  pts.emplace_back(0.0f, 0.0f, 1.0f);
  pts.emplace_back(0.0f, 0.0f, 1.0f);
  no.scale = 1.0;
  normalize(PointsView::of(pts), no, c);
  const double mean_x = c.norm.centre.x();
  EXPECT_LT(mean_x, 0.5);
  no.centre = CentreMode::BoxMiddle;
  normalize(PointsView::of(pts), no, c);
  EXPECT_DOUBLE_EQ(c.norm.centre.x(), 0.5);
}

TEST(Normalization, DepthGateRemovesFarWall)
{
  // Object at 0.75 m in front of a wall at 1.5 m filling the rest of the crop.
  const Intrinsics K = Intrinsics::linemod();
  const Mesh obj = compoundObject();
  const DepthRenderer r(K);
  DepthImage depth;
  LabelImage labels;
  Mesh wall = makePlane(3.0f, 3.0f);
  r.render({RenderItem{&obj, makePose(Eigen::Vector3d::UnitX(), 2.6, Eigen::Vector3d(0, 0, 0.75)), 1},
            RenderItem{&wall, makePose(Eigen::Vector3d::UnitX(), 0.0, Eigen::Vector3d(0, 0, 1.5)), 2}},
           depth, &labels);
  // The object's box (the wall shows in its corners).
  const Box box = labelBox(labels, 1);
  const std::vector<Eigen::Vector3f> pts = depthToPoints(depth, K, box);
  std::size_t wall_px = 0;
  for (const auto& p : pts)
    wall_px += (p.allFinite() && p.z() > 1.2f);
  ASSERT_GT(wall_px, 100u);
  NormalizationOptions no;
  no.phi = obj.diameter();
  NormalizedCloud gated, open;
  normalize(PointsView::of(pts, box.width, box.height), no, gated);
  EXPECT_EQ(gated.n_gated, wall_px);
  EXPECT_LT(gated.norm.alpha, 1.2 * no.phi);
  no.depth_gate = false;
  normalize(PointsView::of(pts, box.width, box.height), no, open);
  EXPECT_EQ(open.n_gated, 0u);
  EXPECT_GT(open.norm.alpha, 0.6); // the wall's depth dominates the extent
  ActiveLattice Ag, Ao;
  Ag.build(gated.u, no.N);
  Ao.build(open.u, no.N);
  std::printf("depth gate: %zu wall pixels gated; alpha %.3f m (gated) vs %.3f m; active %zu vs %zu\n", gated.n_gated,
              gated.norm.alpha, open.norm.alpha, Ag.size(), Ao.size());
}

TEST(ActiveLattice, NeighbourhoodsAndIndices)
{
  ActiveLattice A;
  A.build({Eigen::Vector3f(2.5f, 3.2f, 0.0f)}, 10);
  EXPECT_EQ(A.size(), 64u);
  for (int a = 1; a <= 4; ++a)
    for (int b = 2; b <= 5; ++b)
      for (int c = -1; c <= 2; ++c)
        EXPECT_TRUE(A.contains({a, b, c}));
  EXPECT_FALSE(A.contains({0, 3, 0}));
  EXPECT_FALSE(A.contains({2, 3, 3}));
  EXPECT_EQ(A.linearIndex({-1, -1, -1}), 0u);
  EXPECT_EQ(A.linearIndex({0, 0, 1}), std::uint32_t((1 * 13 + 1) * 13 + 2));
  EXPECT_TRUE(std::is_sorted(A.indices().begin(), A.indices().end()));
  for (std::size_t s = 0; s < A.size(); ++s) {
    EXPECT_EQ(A.slotOf(A.vertex(s)), long(s));
    EXPECT_EQ(A.linearIndex(A.vertex(s)), A.indices()[s]);
  }
  // A second point sharing part of the neighbourhood: union, sorted, rebuilt in place.
  A.build({Eigen::Vector3f(2.5f, 3.2f, 0.0f), Eigen::Vector3f(3.5f, 3.2f, 0.0f)}, 10);
  EXPECT_EQ(A.size(), 80u);
  A.build({Eigen::Vector3f(9.99f, 9.99f, 9.99f)}, 10);
  EXPECT_EQ(A.size(), 64u);
  EXPECT_TRUE(A.contains({11, 11, 11}));
  EXPECT_FALSE(A.contains({2, 3, 0})); // the old build was cleared
  EXPECT_THROW(A.buildFromVertices({Eigen::Vector3i(12, 0, 0)}, 10), Error);
}

TEST(HoCPComputer, WeightThresholdFitsWeightsAndLeavesOutFarControlPoints)
{
  const Mesh obj = compoundObject();
  const std::vector<Eigen::Vector3f> pts =
      renderPoints(obj, makePose(Eigen::Vector3d(1, 0.3, 0), 2.4, Eigen::Vector3d(0.01, 0.0, 0.75)));
  const PointsView view = organizedView(pts);
  std::vector<int> centres;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (pts[i].allFinite() && (i % 16) == 0)
      centres.push_back(int(i));
  ASSERT_GT(centres.size(), 50u);
  auto totalMass = [](const PatchSet& p) {
    double m = 0;
    for (std::size_t k = 0; k < p.n; ++k)
      if (p.valid[k])
        m += p.mass(k);
    return m;
  };
  for (WeightSolver solver : {WeightSolver::Multilevel, WeightSolver::LeastSquares}) {
    HoCPComputer counts, thresholded;
    for (HoCPComputer* hc : {&counts, &thresholded}) {
      hc->normalization.N = 32; // small: the exact solver is ~50x slower than the fast one
      hc->normalization.phi = obj.diameter();
      hc->hocp.solver = solver;
    }
    thresholded.hocp.max_abs_weight = 0.5f;
    counts.compute(view, centres);
    thresholded.compute(view, centres);
    EXPECT_TRUE(counts.fit().weights.empty()) << "the count histogram needs no weight solve";
    ASSERT_EQ(thresholded.fit().weights.size(), thresholded.lattice().size());
    // Control points far from the zero set (|w| > 0.5 cell) exist on any crop: the outer
    // shell of the active lattice is ~2 cells from the surface.
    std::size_t far = 0;
    for (float w : thresholded.fit().weights)
      far += std::abs(w) > 0.5f;
    EXPECT_GT(far, thresholded.lattice().size() / 10);
    EXPECT_LT(totalMass(thresholded.patches()), 0.95 * totalMass(counts.patches()));
    EXPECT_GT(totalMass(thresholded.patches()), 0.0);
  }
  // The |w| histogram carries the weights, not counts.
  HoCPComputer weighted;
  weighted.normalization.N = 32;
  weighted.normalization.phi = obj.diameter();
  weighted.hocp.weighting = HistogramWeighting::AbsWeight;
  weighted.compute(view, centres);
  std::size_t fractional = 0;
  for (float v : weighted.patches().histograms)
    fractional += std::isfinite(v) && v != std::floor(v);
  EXPECT_GT(fractional, 0u);
  // Weights need the pixel neighbours for the normals: an unorganized cloud is refused.
  std::vector<Eigen::Vector3f> finite;
  for (const auto& p : pts)
    if (p.allFinite())
      finite.push_back(p);
  HoCPComputer unorganized;
  unorganized.hocp.max_abs_weight = 0.5f;
  EXPECT_THROW(unorganized.compute(PointsView::of(finite), {0, 1, 2}), Error);
}

TEST(ScaleSpace, MoreControlPointsAndMassAtSmallerScale)
{
  const Mesh obj = compoundObject();
  const std::vector<Eigen::Vector3f> pts =
      renderPoints(obj, makePose(Eigen::Vector3d(1, 0.3, 0), 2.4, Eigen::Vector3d(0.01, 0.0, 0.75)));
  const PointsView view = organizedView(pts);
  HoCPComputer hc;
  hc.normalization.phi = obj.diameter();
  hc.hocp.keep_members = false;
  // Fixed centre pixels: every 16th foreground pixel.
  std::vector<int> centres;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (pts[i].allFinite() && (i % 16) == 0)
      centres.push_back(int(i));
  ASSERT_GT(centres.size(), 50u);
  std::size_t prev_active = std::numeric_limits<std::size_t>::max();
  double prev_mass = std::numeric_limits<double>::infinity(), prev_patch = prev_mass;
  int prev_w = std::numeric_limits<int>::max();
  const std::size_t probe = centres.size() / 2;
  for (int i = 0; i <= 4; ++i) {
    hc.normalization.scale = std::pow(2.0, i / 4.0);
    hc.compute(view, centres);
    double mass = 0;
    for (std::size_t k = 0; k < hc.patches().n; ++k)
      if (hc.patches().valid[k])
        mass += hc.patches().mass(k);
    const double patch = hc.patches().mass(probe);
    std::printf("s = %.3f: active %zu, w %d, total mass %.0f, probe patch mass %.0f, dropped %zu\n",
                hc.normalization.scale, hc.lattice().size(), hc.window(), mass, patch, hc.cloud().n_dropped);
    EXPECT_LT(hc.lattice().size(), prev_active);
    EXPECT_LT(mass, prev_mass);
    EXPECT_LT(patch, prev_patch);
    EXPECT_LT(hc.window(), prev_w);
    if (i == 4) {
      EXPECT_EQ(hc.cloud().n_dropped, 0u);
    }
    prev_active = hc.lattice().size();
    prev_mass = mass;
    prev_patch = patch;
    prev_w = hc.window();
  }
}

// ---- invariances ---------------------------------------------------------------------------

std::vector<Eigen::Vector3f> quantised(std::vector<Eigen::Vector3f> pts)
{
  for (auto& p : pts)
    if (p.allFinite())
      p = (p * 4096.f).array().round().matrix() / 4096.f; // dyadic: sums are exact
  return pts;
}

TEST(Invariance, TranslationPointOrderAndNaN)
{
  const Mesh obj = compoundObject();
  const std::vector<Eigen::Vector3f> org =
      quantised(renderPoints(obj, makePose(Eigen::Vector3d(0.2, 1, 0), 2.2, Eigen::Vector3d(0.0, 0.02, 0.74))));
  // Unorganized list of the valid points, and centres.
  std::vector<Eigen::Vector3f> pts;
  for (const auto& p : org)
    if (p.allFinite())
      pts.push_back(p);
  std::vector<int> centres;
  for (int i = 0; i < int(pts.size()); i += 37)
    centres.push_back(i);
  HoCPComputer ref;
  ref.normalization.phi = obj.diameter();
  ref.compute(PointsView::of(pts), centres);
  ASSERT_GT(ref.lattice().size(), 1000u);
  const std::vector<float> H = ref.patches().histograms;
  const std::vector<std::uint32_t> I = ref.lattice().indices();

  // Translation by a dyadic vector.
  {
    std::vector<Eigen::Vector3f> moved = pts;
    for (auto& p : moved)
      p += Eigen::Vector3f(0.125f, -0.0625f, 0.25f);
    HoCPComputer hc;
    hc.normalization.phi = obj.diameter();
    hc.compute(PointsView::of(moved), centres);
    EXPECT_EQ(hc.lattice().indices(), I);
    EXPECT_EQ(hc.patches().histograms, H);
  }
  // Point order: a permutation, with the centres following their points.
  {
    std::vector<int> perm(pts.size());
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), std::mt19937(3));
    std::vector<Eigen::Vector3f> shuffled(pts.size());
    std::vector<int> where(pts.size());
    for (std::size_t k = 0; k < perm.size(); ++k) {
      shuffled[k] = pts[std::size_t(perm[k])];
      where[std::size_t(perm[k])] = int(k);
    }
    std::vector<int> c2;
    for (int c : centres)
      c2.push_back(where[std::size_t(c)]);
    HoCPComputer hc;
    hc.normalization.phi = obj.diameter();
    hc.compute(PointsView::of(shuffled), c2);
    EXPECT_EQ(hc.lattice().indices(), I);
    EXPECT_EQ(hc.patches().histograms, H);
  }
  // NaN points (and points behind the camera) are ignored.
  {
    std::vector<Eigen::Vector3f> noisy;
    std::vector<int> c3;
    std::size_t next = 0;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      if (k % 5 == 0)
        noisy.emplace_back(kNaN, 0.f, 0.f);
      if (k % 7 == 0)
        noisy.emplace_back(0.f, 0.f, kNaN);
      if (next < centres.size() && int(k) == centres[next]) {
        c3.push_back(int(noisy.size()));
        ++next;
      }
      noisy.push_back(pts[k]);
    }
    HoCPComputer hc;
    hc.normalization.phi = obj.diameter();
    hc.compute(PointsView::of(noisy), c3);
    EXPECT_EQ(hc.cloud().n_valid, pts.size());
    EXPECT_EQ(hc.lattice().indices(), I);
    EXPECT_EQ(hc.patches().histograms, H);
  }
}

// ---- the histogram -------------------------------------------------------------------------

TEST(Histogram, HandBuiltConfiguration)
{
  // w = 32: r_max = 32 / sqrt 2 = 22.63, r_min = r_max / 16 = 1.414, ln(r_max / r_min) = ln 16.
  // d = 256: h_r = 4, h_theta = 8, h_phi = 8. Centre (20.3, 19.8, 20.2) snaps to (20, 20, 20).
  // offset      r      t_r = floor(4 ln(r/1.414)/ln 16)  t_theta = floor(4 (1 + z/r))  t_phi = floor(8 (atan2(y,x)+pi)/2pi) mod 8  bin
  // (0,0,0)     0      r = 0 -> (0, 4, 0)                                                                                            32
  // (3,0,0)     3      floor(1.085) = 1                   4                             floor(4.0) = 4                               100
  // (0,5,0)     5      floor(1.822) = 1                   4                             floor(6.0) = 6                               102
  // (-4,0,0)    4      floor(1.500) = 1                   4                             floor(8.0) mod 8 = 0                         96
  // (0,0,-5)    5      1                                  floor(0) = 0                  atan2(0,0) = 0 -> 4                          68
  // (0,0,7)     7      floor(2.307) = 2                   floor(8) -> clamp 7           4                                            188
  // (15,14,0)   20.52  floor(3.859) = 3                   4                             floor(4.956) = 4                             228
  // (2,-1,2)    3      1                                  floor(6.667) = 6              floor(3.410) = 3                             115
  // (1,0,0)     1      r < r_min -> 0                     4                             4                                            36
  // (17,0,0): outside the window (|a| > 16). (0,0,17): outside the depth cube; with the whole
  // column: r = 17, floor(3.587) = 3, t_theta 7, t_phi 4 -> 252.
  const Eigen::Vector3i c0(20, 20, 20);
  const std::vector<Eigen::Vector3i> offs = {{0, 0, 0},   {3, 0, 0},  {0, 5, 0}, {-4, 0, 0}, {0, 0, -5}, {0, 0, 7},
                                             {15, 14, 0}, {2, -1, 2}, {1, 0, 0}, {3, 0, 0},  {17, 0, 0}, {0, 0, 17}};
  const std::map<int, float> expected = {{32, 1},  {100, 1}, {102, 1}, {96, 1}, {68, 1},
                                         {188, 1}, {228, 1}, {115, 1}, {36, 1}};
  std::vector<Eigen::Vector3i> verts;
  for (const auto& o : offs)
    verts.push_back(c0 + o);
  ActiveLattice A;
  A.buildFromVertices(verts, 40);
  EXPECT_EQ(A.size(), offs.size() - 1); // the duplicate is merged
  const std::vector<Eigen::Vector3f> centres = {Eigen::Vector3f(20.3f, 19.8f, 20.2f)};

  for (DepthRange range : {DepthRange::Cube, DepthRange::Column}) {
    HoCPOptions o;
    o.d = 256;
    o.depth_range = range;
    HoCPExtractor ex(o);
    PatchSet P;
    ex.compute(A, centres, 32, P);
    ASSERT_EQ(P.n, 1u);
    EXPECT_EQ(P.centre[0], c0);
    std::map<int, float> got;
    for (int b = 0; b < 256; ++b)
      if (P.histogram(0)[b] != 0)
        got[b] = P.histogram(0)[b];
    std::map<int, float> want = expected;
    if (range == DepthRange::Column)
      want[252] = 1;
    EXPECT_EQ(got, want);
    EXPECT_EQ(P.member_count[0], want.size());
    // The member list holds exactly the counted offsets.
    std::vector<std::array<int, 3>> members;
    P.forEachMember(0, [&](int a, int b, int z, std::uint32_t slot) {
      members.push_back({a, b, z});
      EXPECT_EQ(A.vertex(slot), c0 + Eigen::Vector3i(a, b, z));
    });
    EXPECT_EQ(members.size(), want.size());
  }
  // The reference formula agrees with the hand values.
  double r_min, r_max;
  hocpRadii(32, r_min, r_max);
  const HistogramSplit sp = HistogramSplit::forDimension(256);
  EXPECT_EQ(hocpBin({0, 0, 0}, r_min, r_max, sp), 32);
  EXPECT_EQ(hocpBin({-4, 0, 0}, r_min, r_max, sp), 96);
  EXPECT_EQ(hocpBin({0, 0, 7}, r_min, r_max, sp), 188);
  EXPECT_EQ(hocpBin({2, -1, 2}, r_min, r_max, sp), 115);
  // d = 128 (4 x 4 x 8): (0,0,-5) -> t_r 1, t_theta 0, t_phi 4 -> (1*4 + 0)*8 + 4 = 36.
  EXPECT_EQ(hocpBin({0, 0, -5}, r_min, r_max, HistogramSplit::forDimension(128)), 36);
  // d = 512 (4 x 8 x 16): (0,5,0) -> t_phi floor(16 * 0.75) = 12 -> (1*8 + 4)*16 + 12 = 204.
  EXPECT_EQ(hocpBin({0, 5, 0}, r_min, r_max, HistogramSplit::forDimension(512)), 204);
}

TEST(Histogram, EmptyAndInvalidPatches)
{
  ActiveLattice A;
  A.buildFromVertices({Eigen::Vector3i(2, 2, 2), Eigen::Vector3i(3, 2, 2)}, 40);
  HoCPExtractor ex;
  PatchSet P;
  ex.compute(A, {Eigen::Vector3f(30, 30, 30), Eigen::Vector3f(kNaN, 1, 1), Eigen::Vector3f(2, 2, 2)}, 10, P);
  ASSERT_EQ(P.n, 3u);
  // A valid centre with no member: all-zero histogram.
  EXPECT_TRUE(P.valid[0]);
  EXPECT_EQ(P.member_count[0], 0u);
  for (int b = 0; b < P.d; ++b)
    EXPECT_EQ(P.histogram(0)[b], 0.f);
  // An invalid centre: NaN histogram, no members.
  EXPECT_FALSE(P.valid[1]);
  for (int b = 0; b < P.d; ++b)
    EXPECT_TRUE(std::isnan(P.histogram(1)[b]));
  EXPECT_EQ(P.run_begin[1], P.run_begin[2]);
  EXPECT_EQ(P.mass(2), 2.f);
}

// The fast run/segment path against the per-member reference formula, on a real crop, for
// every split, both depth ranges and the farthest-member r_max.
TEST(Histogram, FastPathMatchesReferenceFormula)
{
  const Mesh obj = compoundObject();
  const std::vector<Eigen::Vector3f> pts =
      renderPoints(obj, makePose(Eigen::Vector3d(1, 0.5, 0.2), 2.3, Eigen::Vector3d(0.0, 0.0, 0.75)));
  const PointsView view = organizedView(pts);
  for (int d : {128, 256, 512})
    for (DepthRange range : {DepthRange::Cube, DepthRange::Column})
      for (RMaxMode rm : {RMaxMode::Fixed, RMaxMode::FarthestMember}) {
        HoCPComputer hc;
        hc.normalization.phi = obj.diameter();
        hc.hocp.d = d;
        hc.hocp.depth_range = range;
        hc.hocp.r_max = rm;
        hc.computeStride(view, 24);
        const PatchSet& P = hc.patches();
        ASSERT_GT(P.n, 10u);
        const HistogramSplit sp = HistogramSplit::forDimension(d);
        std::size_t mismatches = 0;
        for (std::size_t i = 0; i < P.n; ++i) {
          std::vector<float> ref(std::size_t(d), 0.f);
          double r_min, r_max;
          hocpRadii(P.window, r_min, r_max);
          if (rm == RMaxMode::FarthestMember) {
            r_max = 0;
            P.forEachMember(i, [&](int a, int b, int z, std::uint32_t) {
              r_max = std::max(r_max, std::sqrt(double(a * a + b * b + z * z)));
            });
            r_min = std::max(1.0, r_max / 16.0);
          }
          std::uint32_t n = 0;
          P.forEachMember(i, [&](int a, int b, int z, std::uint32_t slot) {
            ++ref[std::size_t(hocpBin({a, b, z}, r_min, r_max, sp))];
            ++n;
            EXPECT_EQ(hc.lattice().vertex(slot), P.centre[i] + Eigen::Vector3i(a, b, z));
            const int half = P.window / 2;
            EXPECT_LE(std::max(std::abs(a), std::abs(b)), half);
            if (range == DepthRange::Cube) {
              EXPECT_LE(std::abs(z), half);
            }
          });
          EXPECT_EQ(n, P.member_count[i]);
          // Brute force membership: every active vertex in the window is a member.
          std::uint32_t brute = 0;
          const int half = P.window / 2;
          for (std::size_t s = 0; s < hc.lattice().size(); ++s) {
            const Eigen::Vector3i v = hc.lattice().vertex(s) - P.centre[i];
            brute += std::abs(v.x()) <= half && std::abs(v.y()) <= half &&
                     (range == DepthRange::Column || std::abs(v.z()) <= half);
          }
          EXPECT_EQ(brute, P.member_count[i]);
          for (int b = 0; b < d; ++b)
            mismatches += ref[std::size_t(b)] != P.histogram(i)[b];
        }
        EXPECT_EQ(mismatches, 0u) << "d " << d << " column " << (range == DepthRange::Column) << " farthest "
                                  << (rm == RMaxMode::FarthestMember);
      }
}

TEST(Histogram, WeightedVariantAndThreshold)
{
  const Mesh obj = compoundObject();
  const std::vector<Eigen::Vector3f> pts =
      renderPoints(obj, makePose(Eigen::Vector3d(1, 0, 0), 2.5, Eigen::Vector3d(0.0, 0.0, 0.75)));
  const PointsView view = organizedView(pts);
  NormalizationOptions no;
  no.N = 50;
  no.phi = obj.diameter();
  NormalizedCloud cloud;
  normalize(view, no, cloud);
  ActiveLattice A;
  A.build(cloud.u, no.N);
  std::vector<Eigen::Vector3f> normals;
  estimateOrganizedNormals(view, cloud, normals);
  const FitResult fit = fitMultilevel(A, cloud.u, normals);
  std::vector<int> px;
  centresByStride(cloud, 16, px);
  std::vector<Eigen::Vector3f> centres;
  centresOfInputs(cloud, px, centres);
  const int w = windowSize(HoCPOptions{}, no.N, cloud.extent);

  HoCPOptions o;
  o.weighting = HistogramWeighting::AbsWeight;
  HoCPExtractor ex(o);
  PatchSet P;
  ex.compute(A, centres, w, P, &fit.weights);
  for (std::size_t i = 0; i < P.n; ++i) {
    double sum = 0;
    P.forEachMember(i, [&](int, int, int, std::uint32_t s) { sum += std::abs(fit.weights[s]); });
    EXPECT_NEAR(P.mass(i), sum, 1e-3 * (1 + sum));
  }
  EXPECT_THROW(ex.compute(A, centres, w, P, nullptr), Error);

  // Threshold: only control points near the zero set (|w| small) are kept.
  o.weighting = HistogramWeighting::Count;
  o.max_abs_weight = 0.5f;
  ex.setOptions(o);
  ex.compute(A, centres, w, P, &fit.weights);
  HoCPExtractor plain;
  PatchSet Q;
  plain.compute(A, centres, w, Q);
  std::size_t fewer = 0;
  for (std::size_t i = 0; i < P.n; ++i) {
    P.forEachMember(i, [&](int, int, int, std::uint32_t s) { EXPECT_LE(std::abs(fit.weights[s]), 0.5f); });
    EXPECT_LE(P.member_count[i], Q.member_count[i]);
    fewer += P.member_count[i] < Q.member_count[i];
  }
  EXPECT_GT(fewer, 0u);
  // A threshold that removes everything gives empty (all-zero) patches.
  o.max_abs_weight = 1e-30f;
  ex.setOptions(o);
  ex.compute(A, centres, w, P, &fit.weights);
  for (std::size_t i = 0; i < P.n; ++i)
    EXPECT_EQ(P.mass(i), 0.f);
}

// ---- discriminativeness --------------------------------------------------------------------

struct Discrimination {
  double same = 0, diff = 0; // mean L2 distance
  double top1 = 0;           // fraction whose nearest view-2 patch is the same part (< 0.1 Phi)
  std::size_t parts = 0;
};

Discrimination discriminate(const Mesh& mesh, const char* name)
{
  const Intrinsics K = Intrinsics::linemod();
  const double phi = mesh.diameter();
  const Pose p1 = makePose(Eigen::Vector3d(1, 0.2, 0), 2.3, Eigen::Vector3d(0.0, 0.0, 0.75));
  // The second view: the object turned by 8 degrees about the camera's y axis and moved.
  Pose p2 = p1;
  p2.linear() = Eigen::AngleAxisd(8.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix() * p1.linear();
  p2.translation() += Eigen::Vector3d(0.01, -0.005, 0.01);
  const DepthRenderer r(K);
  const DepthImage d1 = r.render(mesh, p1), d2 = r.render(mesh, p2);
  // Model points visible in both views (depth test), far enough from each other.
  std::vector<Eigen::Vector3f> parts;
  std::vector<int> px1, px2;
  for (std::size_t v = 0; v < mesh.vertices.size(); v += 7) {
    const Eigen::Vector3d m = mesh.vertices[v].cast<double>();
    bool ok = true;
    int pix[2];
    for (int k = 0; k < 2 && ok; ++k) {
      const Pose& p = k ? p2 : p1;
      const DepthImage& d = k ? d2 : d1;
      const Eigen::Vector3d c = p * m;
      const Eigen::Vector2d uv = K.project(c);
      const int x = int(std::floor(uv.x())), y = int(std::floor(uv.y()));
      ok = d.inside(x, y) && d(x, y) > 0 && std::abs(d(x, y) - c.z()) < 0.002;
      pix[k] = y * K.width + x;
    }
    if (!ok)
      continue;
    bool far = true;
    for (const auto& q : parts)
      far &= (q - mesh.vertices[v]).norm() > 0.04 * phi;
    if (!far)
      continue;
    parts.push_back(mesh.vertices[v]);
    px1.push_back(pix[0]);
    px2.push_back(pix[1]);
  }
  HoCPComputer h1, h2;
  h1.normalization.phi = h2.normalization.phi = phi;
  h1.compute(PointsView::of(depthToPoints(d1, K), K.width, K.height), px1);
  h2.compute(PointsView::of(depthToPoints(d2, K), K.width, K.height), px2);
  Discrimination res;
  std::size_t nd = 0, hits = 0;
  const int d = h1.patches().d;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (!h1.patches().valid[i] || !h2.patches().valid[i])
      continue;
    ++res.parts;
    res.same += l2(h1.patches().histogram(i), h2.patches().histogram(i), d);
    double best = std::numeric_limits<double>::infinity();
    std::size_t best_j = 0;
    for (std::size_t j = 0; j < parts.size(); ++j) {
      if (!h2.patches().valid[j])
        continue;
      const double dist = l2(h1.patches().histogram(i), h2.patches().histogram(j), d);
      if (dist < best) {
        best = dist;
        best_j = j;
      }
      if ((parts[i] - parts[j]).norm() > 0.3 * phi) {
        res.diff += dist;
        ++nd;
      }
    }
    hits += (parts[i] - parts[best_j]).norm() < 0.1 * phi;
  }
  res.same /= double(std::max<std::size_t>(1, res.parts));
  res.diff /= double(std::max<std::size_t>(1, nd));
  res.top1 = double(hits) / double(std::max<std::size_t>(1, res.parts));
  std::printf("[%s] discriminativeness over %zu parts: mean HoCP L2 same part %.1f, different parts "
              "(> 0.3 Phi apart) %.1f, ratio %.2f; nearest patch is the same part (< 0.1 Phi) for %.0f%%\n",
              name, res.parts, res.same, res.diff, res.diff / res.same, 100 * res.top1);
  return res;
}

TEST(Discriminativeness, SamePartCloserThanDifferentParts)
{
  const Discrimination c = discriminate(compoundObject(), "compound");
  ASSERT_GT(c.parts, 20u);
  EXPECT_LT(c.same, c.diff);
  const std::string path = std::string(HOCP_SHARED_DATA) + "/lmo/models/obj_000008.ply";
  if (std::filesystem::exists(path)) {
    const Discrimination m = discriminate(loadMesh(path, LengthUnit::Millimetres), "lmo obj_000008");
    ASSERT_GT(m.parts, 20u);
    EXPECT_LT(m.same, m.diff);
  }
}

// ---- error paths ---------------------------------------------------------------------------

TEST(Errors, CoreReportsBadInputAndOptions)
{
  NormalizationOptions no;
  no.depth_gate = false;
  NormalizedCloud c;
  EXPECT_THROW(normalize(PointsView(), no, c), Error);
  std::vector<Eigen::Vector3f> nan_pts(100, Eigen::Vector3f::Constant(kNaN));
  EXPECT_THROW(normalize(PointsView::of(nan_pts, 10, 10), no, c), Error);
  std::vector<Eigen::Vector3f> one(3, Eigen::Vector3f(0.1f, 0.2f, 0.7f));
  EXPECT_THROW(normalize(PointsView::of(one), no, c), Error); // zero extent
  std::vector<Eigen::Vector3f> line = {Eigen::Vector3f(0, 0, 1), Eigen::Vector3f(0.1f, 0, 1)};
  no.N = 1;
  EXPECT_THROW(normalize(PointsView::of(line), no, c), Error);
  no.N = 100;
  no.scale = 0;
  EXPECT_THROW(normalize(PointsView::of(line), no, c), Error);
  no.scale = 1;
  no.depth_gate = true; // without phi
  try {
    normalize(PointsView::of(line), no, c);
    ADD_FAILURE() << "expected hocp::Error";
  }
  catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("phi"), std::string::npos) << e.what();
  }
  no.depth_gate = false;
  normalize(PointsView::of(line), no, c);
  std::vector<int> px;
  EXPECT_THROW(centresByStride(c, 4, px), Error); // unorganized
  std::vector<Eigen::Vector3f> normals;
  EXPECT_THROW(estimateOrganizedNormals(PointsView::of(line), c, normals), Error);
  HoCPComputer hc;
  hc.normalization = no;
  EXPECT_THROW(hc.computeStride(PointsView::of(line), 4), Error);

  HoCPOptions o;
  o.g = 0;
  EXPECT_THROW(HoCPExtractor{o}, Error);
  o.g = 1.5;
  EXPECT_THROW(HoCPExtractor{o}, Error);
  o.g = 0.5;
  o.d = 300;
  EXPECT_THROW(HoCPExtractor{o}, Error);
  EXPECT_THROW(HistogramSplit::forDimension(64), Error);
  HoCPExtractor ex;
  ActiveLattice A;
  A.buildFromVertices({Eigen::Vector3i(1, 1, 1)}, 10);
  PatchSet P;
  EXPECT_THROW(ex.compute(A, {Eigen::Vector3f(1, 1, 1)}, -1, P), Error);
  ActiveLattice empty;
  empty.buildFromVertices({}, 10);
  EXPECT_THROW(fitLeastSquares(empty, {}, {}), Error);
  EXPECT_THROW(fitMultilevel(A, {Eigen::Vector3f(1, 1, 1)}, {}), Error); // normals size
}

// ---- pcl::HoCPEstimation -------------------------------------------------------------------

TEST(HoCPEstimation, MatchesCoreAndMarksInvalidCentres)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh obj = compoundObject();
  const DepthImage depth =
      DepthRenderer(K).render(obj, makePose(Eigen::Vector3d(1, 0.2, 0), 2.3, Eigen::Vector3d(0, 0, 0.75)));
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud = depthToCloud(depth, K);
  ASSERT_TRUE(cloud->isOrganized());
  pcl::IndicesPtr idx(new pcl::Indices);
  for (int i = 0; i < int(cloud->size()); i += 97)
    idx->push_back(i); // many NaN background pixels

  pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature256> est;
  EXPECT_EQ(est.getDimension(), 256);
  est.setInputCloud(cloud);
  est.setIndices(idx);
  est.setResolution(100);
  est.setPatchSize(0.5);
  est.setModelDiameter(obj.diameter());
  pcl::PointCloud<pcl::HoCPSignature256> out;
  est.compute(out);
  ASSERT_TRUE(est.getLastError().empty()) << est.getLastError();
  ASSERT_EQ(out.size(), idx->size());
  EXPECT_FALSE(out.is_dense);

  HoCPComputer hc;
  hc.normalization.phi = obj.diameter();
  std::vector<Eigen::Vector3f> pts = depthToPoints(depth, K);
  hc.compute(PointsView::of(pts, K.width, K.height), std::vector<int>(idx->begin(), idx->end()));
  std::size_t valid = 0, invalid = 0;
  for (std::size_t k = 0; k < idx->size(); ++k) {
    const bool finite = pcl::isFinite((*cloud)[std::size_t((*idx)[k])]);
    if (!finite) {
      ++invalid;
      for (float v : out[k].histogram)
        EXPECT_TRUE(std::isnan(v));
      continue;
    }
    ++valid;
    EXPECT_TRUE(std::equal(out[k].histogram, out[k].histogram + 256, hc.patches().histogram(k)));
  }
  EXPECT_GT(valid, 20u);
  EXPECT_GT(invalid, 20u);
  EXPECT_EQ(est.getActiveLattice().indices(), hc.lattice().indices());

  // Stride mode: centres on every 8th row and column, returned by getIndices().
  pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature128> est2;
  est2.setInputCloud(cloud);
  est2.setModelDiameter(obj.diameter());
  est2.setPatchStride(8);
  pcl::PointCloud<pcl::HoCPSignature128> out2;
  est2.compute(out2);
  ASSERT_TRUE(est2.getLastError().empty()) << est2.getLastError();
  ASSERT_EQ(out2.size(), est2.getIndices()->size());
  EXPECT_TRUE(out2.is_dense);
  for (int i : *est2.getIndices()) {
    EXPECT_EQ((i % K.width) % 8, 0);
    EXPECT_EQ((i / K.width) % 8, 0);
  }
}

// The stride centres take PCL's place for fake indices. PCLBase::initCompute refills only
// the tail of those when their size differs from the cloud's, so a later compute() with
// stride 1 (or another stride) must not keep the earlier centres at the front: each compute
// gives what a fresh estimator gives.
TEST(HoCPEstimation, ASecondComputeWithAnotherStrideIsAFreshOne)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh obj = compoundObject();
  const DepthImage depth =
      DepthRenderer(K).render(obj, makePose(Eigen::Vector3d(1, 0.2, 0), 2.3, Eigen::Vector3d(0, 0, 0.75)));
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud = depthToCloud(depth, K);
  auto configured = [&](pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature128>& e, int stride) {
    e.setInputCloud(cloud);
    e.setModelDiameter(obj.diameter());
    e.setPatchStride(stride);
  };
  pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature128> reused;
  pcl::PointCloud<pcl::HoCPSignature128> out;
  for (int stride : {8, 1, 12, 8}) {
    configured(reused, stride);
    reused.compute(out);
    ASSERT_TRUE(reused.getLastError().empty()) << reused.getLastError();
    pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature128> fresh;
    configured(fresh, stride);
    pcl::PointCloud<pcl::HoCPSignature128> expected;
    fresh.compute(expected);
    ASSERT_EQ(out.size(), expected.size()) << "stride " << stride;
    EXPECT_EQ(*reused.getIndices(), *fresh.getIndices()) << "stride " << stride;
    if (stride == 1)
      EXPECT_EQ(out.size(), cloud->size());
    for (std::size_t i = 0; i < out.size(); i += 37)
      for (int b = 0; b < 128; ++b) {
        const float x = out[i].histogram[b], y = expected[i].histogram[b];
        EXPECT_TRUE(x == y || (std::isnan(x) && std::isnan(y))) << "stride " << stride << ", patch " << i;
      }
  }
}

// setSearchSurface() as in PCL's features: the neighbourhoods (the normalised cloud and its
// lattice) come from the surface, the centres are the input's points. A centre that is a
// surface point gets the descriptor it has when the surface is the input; one outside the
// surface's unit cube gets NaN.
TEST(HoCPEstimation, SearchSurfaceGivesTheNeighbourhoods)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh obj = compoundObject();
  const DepthImage depth =
      DepthRenderer(K).render(obj, makePose(Eigen::Vector3d(0.3, 1, 0), 1.1, Eigen::Vector3d(0, 0, 0.8)));
  pcl::PointCloud<pcl::PointXYZ>::Ptr scene = depthToCloud(depth, K);
  using Estimation = pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature128>;
  auto same = [](const pcl::HoCPSignature128& a, const pcl::HoCPSignature128& b) {
    for (int i = 0; i < 128; ++i)
      if (!(a.histogram[i] == b.histogram[i] || (std::isnan(a.histogram[i]) && std::isnan(b.histogram[i]))))
        return false;
    return true;
  };

  // One background pixel gets a point far behind the object: the depth gate removes it.
  const std::size_t far_pixel = std::size_t(10) * scene->width + 10;
  ASSERT_FALSE(pcl::isFinite((*scene)[far_pixel]));
  (*scene)[far_pixel] = pcl::PointXYZ(-0.3f, -0.2f, 0.8f + 3.f * float(obj.diameter()));

  // The reference: the whole scene is the input, some of its points the centres.
  pcl::IndicesPtr picked(new pcl::Indices{int(far_pixel)});
  for (std::size_t i = 0; i < scene->size(); i += 41)
    if (pcl::isFinite((*scene)[i]))
      picked->push_back(int(i));
  ASSERT_GT(picked->size(), 50u);
  Estimation whole;
  whole.setInputCloud(scene);
  whole.setIndices(picked);
  whole.setModelDiameter(obj.diameter());
  pcl::PointCloud<pcl::HoCPSignature128> expected;
  whole.compute(expected);
  ASSERT_EQ(expected.size(), picked->size());

  // The picked points alone as the input, the scene as the surface, and one point far away.
  pcl::PointCloud<pcl::PointXYZ>::Ptr centres(new pcl::PointCloud<pcl::PointXYZ>);
  for (int i : *picked)
    centres->push_back((*scene)[std::size_t(i)]);
  centres->push_back(pcl::PointXYZ(1.f, 1.f, 3.f));
  Estimation on_surface;
  on_surface.setInputCloud(centres);
  on_surface.setSearchSurface(scene);
  on_surface.setModelDiameter(obj.diameter());
  pcl::PointCloud<pcl::HoCPSignature128> out;
  on_surface.compute(out);
  ASSERT_TRUE(on_surface.getLastError().empty()) << on_surface.getLastError();
  ASSERT_EQ(out.size(), centres->size());
  std::size_t described = 0;
  for (std::size_t i = 0; i < picked->size(); ++i) {
    EXPECT_TRUE(same(out[i], expected[i])) << "centre " << i;
    described += !std::isnan(out[i].histogram[0]);
  }
  EXPECT_GT(described, picked->size() / 2);
  EXPECT_TRUE(std::isnan(out[0].histogram[0])) << "a centre the depth gate removes";
  EXPECT_TRUE(std::isnan(out.back().histogram[0])) << "a centre outside the surface's unit cube";
  EXPECT_FALSE(out.is_dense);

  // Without the surface the picked points are their own neighbourhoods: other descriptors.
  Estimation alone;
  alone.setInputCloud(centres);
  alone.setModelDiameter(obj.diameter());
  pcl::PointCloud<pcl::HoCPSignature128> sparse;
  alone.compute(sparse);
  ASSERT_EQ(sparse.size(), centres->size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < picked->size(); ++i)
    differ += !same(sparse[i], expected[i]);
  EXPECT_GT(differ, picked->size() / 2);

  // A stride over an organized input with a copy of it as the surface: the same centres
  // and descriptors as the input alone (the depth gate removes none of the object).
  pcl::PointCloud<pcl::PointXYZ>::Ptr copy(new pcl::PointCloud<pcl::PointXYZ>(*scene));
  Estimation strided, strided_on_copy;
  for (Estimation* e : {&strided, &strided_on_copy}) {
    e->setInputCloud(scene);
    e->setModelDiameter(obj.diameter());
    e->setPatchStride(7);
  }
  strided_on_copy.setSearchSurface(copy);
  pcl::PointCloud<pcl::HoCPSignature128> a, b;
  strided.compute(a);
  strided_on_copy.compute(b);
  ASSERT_GT(a.size(), 20u);
  ASSERT_EQ(*strided.getIndices(), *strided_on_copy.getIndices());
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    EXPECT_TRUE(same(a[i], b[i])) << "stride centre " << i;
}

TEST(HoCPEstimation, PcdRoundTripAndKdTree)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh obj = compoundObject();
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud = depthToCloud(
      DepthRenderer(K).render(obj, makePose(Eigen::Vector3d(0, 1, 0.3), 2.0, Eigen::Vector3d(0, 0, 0.75))), K);
  pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature512> est;
  est.setInputCloud(cloud);
  est.setModelDiameter(obj.diameter());
  est.setPatchStride(10);
  pcl::PointCloud<pcl::HoCPSignature512>::Ptr out(new pcl::PointCloud<pcl::HoCPSignature512>);
  est.compute(*out);
  ASSERT_GT(out->size(), 20u);

  const std::string file = testing::TempDir() + "hocp_test_descriptors.pcd";
  ASSERT_EQ(pcl::io::savePCDFileBinary(file, *out), 0);
  pcl::PointCloud<pcl::HoCPSignature512> back;
  ASSERT_EQ(pcl::io::loadPCDFile(file, back), 0);
  std::filesystem::remove(file);
  ASSERT_EQ(back.size(), out->size());
  for (std::size_t i = 0; i < back.size(); ++i)
    EXPECT_TRUE(std::equal(back[i].histogram, back[i].histogram + 512, (*out)[i].histogram));

  pcl::KdTreeFLANN<pcl::HoCPSignature512> tree;
  tree.setInputCloud(out);
  EXPECT_EQ(tree.getPointRepresentation()->getNumberOfDimensions(), 512);
  std::size_t self = 0;
  for (std::size_t i = 0; i < out->size(); ++i) {
    pcl::Indices nn;
    std::vector<float> d2;
    ASSERT_EQ(tree.nearestKSearch((*out)[i], 1, nn, d2), 1);
    self += d2[0] == 0.f;
  }
  EXPECT_EQ(self, out->size());
}

TEST(HoCPEstimation, FailsThePclWay)
{
  pcl::HoCPEstimation<pcl::PointXYZ> est;
  pcl::PointCloud<pcl::HoCPSignature256> out;
  // Empty cloud.
  pcl::PointCloud<pcl::PointXYZ>::Ptr empty(new pcl::PointCloud<pcl::PointXYZ>);
  est.setInputCloud(empty);
  est.compute(out);
  EXPECT_EQ(out.size(), 0u);
  EXPECT_FALSE(est.getLastError().empty());
  // All-NaN organized cloud.
  pcl::PointCloud<pcl::PointXYZ>::Ptr nan(new pcl::PointCloud<pcl::PointXYZ>(8, 8, pcl::PointXYZ(kNaN, kNaN, kNaN)));
  nan->is_dense = false;
  est.setInputCloud(nan);
  est.setDepthGate(false);
  est.compute(out);
  EXPECT_EQ(out.size(), 0u);
  EXPECT_NE(est.getLastError().find("no valid point"), std::string::npos) << est.getLastError();
  // Stride on an unorganized cloud.
  pcl::PointCloud<pcl::PointXYZ>::Ptr line(new pcl::PointCloud<pcl::PointXYZ>);
  for (int i = 0; i < 50; ++i)
    line->push_back(pcl::PointXYZ(0.01f * i, 0.002f * i, 0.8f));
  est.setInputCloud(line);
  est.setPatchStride(4);
  est.compute(out);
  EXPECT_EQ(out.size(), 0u);
  EXPECT_NE(est.getLastError().find("organized"), std::string::npos) << est.getLastError();
  // Unorganized with explicit indices works; bad N / g fail; the gate needs Phi.
  est.setPatchStride(1);
  est.compute(out);
  EXPECT_EQ(out.size(), line->size());
  EXPECT_TRUE(est.getLastError().empty()) << est.getLastError();
  // A k or a radius, as other PCL features take, does not apply: a warning, the same result.
  const pcl::PointCloud<pcl::HoCPSignature256> without_k = out;
  est.setKSearch(10);
  testing::internal::CaptureStderr();
  est.compute(out);
  const std::string warned = testing::internal::GetCapturedStderr();
  EXPECT_NE(warned.find("do not apply"), std::string::npos) << warned;
  ASSERT_EQ(out.size(), without_k.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    EXPECT_TRUE(std::equal(out[i].histogram, out[i].histogram + 256, without_k[i].histogram,
                           [](float a, float b) { return a == b || (std::isnan(a) && std::isnan(b)); }));
  est.setKSearch(0);
  est.setResolution(1);
  est.compute(out);
  EXPECT_EQ(out.size(), 0u);
  EXPECT_NE(est.getLastError().find("N = 1"), std::string::npos) << est.getLastError();
  est.setResolution(100);
  est.setPatchSize(0.0);
  est.compute(out);
  EXPECT_EQ(out.size(), 0u);
  est.setPatchSize(0.5);
  est.setDepthGate(true);
  est.compute(out);
  EXPECT_EQ(out.size(), 0u);
  EXPECT_NE(est.getLastError().find("phi"), std::string::npos) << est.getLastError();
  // An empty search surface.
  est.setDepthGate(false);
  est.setSearchSurface(empty);
  est.compute(out);
  EXPECT_EQ(out.size(), 0u);
  EXPECT_NE(est.getLastError().find("search surface is empty"), std::string::npos) << est.getLastError();
}

// The coloured point types are instantiated in the library (no PCL_NO_PRECOMPILE needed) and
// describe their x, y, z exactly as PointXYZ does.
TEST(HoCPEstimation, ColouredInputsGiveTheXyzDescriptors)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh obj = compoundObject();
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz = depthToCloud(
      DepthRenderer(K).render(obj, makePose(Eigen::Vector3d(1, 1, 0), 0.7, Eigen::Vector3d(0, 0, 0.8))), K);
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr rgb(new pcl::PointCloud<pcl::PointXYZRGB>);
  pcl::copyPointCloud(*xyz, *rgb);
  for (auto& p : *rgb)
    p.r = 200, p.g = 10, p.b = 90;
  ASSERT_TRUE(rgb->isOrganized());
  pcl::HoCPEstimation<pcl::PointXYZ, pcl::HoCPSignature128> on_xyz;
  pcl::HoCPEstimation<pcl::PointXYZRGB, pcl::HoCPSignature128> on_rgb;
  on_xyz.setInputCloud(xyz);
  on_rgb.setInputCloud(rgb);
  on_xyz.setModelDiameter(obj.diameter());
  on_rgb.setModelDiameter(obj.diameter());
  on_xyz.setPatchStride(9);
  on_rgb.setPatchStride(9);
  pcl::PointCloud<pcl::HoCPSignature128> a, b;
  on_xyz.compute(a);
  on_rgb.compute(b);
  ASSERT_GT(a.size(), 20u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    EXPECT_TRUE(std::equal(a[i].histogram, a[i].histogram + 128, b[i].histogram,
                           [](float x, float y) { return x == y || (std::isnan(x) && std::isnan(y)); }))
        << "patch " << i;
}

} // namespace
