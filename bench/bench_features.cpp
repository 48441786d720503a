// HoCP features on one core: the default descriptor path (normalise + active lattice +
// HoCP of every patch) and the two weight solvers, on a 640x480 crop of the LM-O driller
// (obj_000008) rendered at 0.75 m with the Linemod intrinsics. N = 100, d = 256, stride 4.
#include <hocp/features/hocp.h>
#include <hocp/features/ibs.h>
#include <hocp/render/rasterizer.h>

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include <cstdlib>

namespace {

struct Crop {
  hocp::Intrinsics K = hocp::Intrinsics::linemod();
  std::vector<Eigen::Vector3f> points; // organized 640 x 480
  double diameter = 0;
};

const Crop& crop()
{
  static const Crop c = [] {
    Crop c;
    const char* env = std::getenv("HOCP_SHARED_DATA");
    const std::string data = env ? env : HOCP_SHARED_DATA;
    const hocp::Mesh mesh = hocp::loadMesh(data + "/lmo/models/obj_000008.ply", hocp::LengthUnit::Millimetres);
    c.diameter = mesh.diameter();
    hocp::Pose pose = hocp::Pose::Identity();
    pose.linear() =
        (Eigen::AngleAxisd(-2.0, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    pose.translation() = Eigen::Vector3d(0.02, -0.01, 0.75);
    const hocp::DepthRenderer renderer(c.K);
    c.points = hocp::depthToPoints(renderer.render(mesh, pose), c.K);
    return c;
  }();
  return c;
}

hocp::PointsView view(const Crop& c) { return hocp::PointsView::of(c.points, c.K.width, c.K.height); }

void BM_LatticeAndDescriptors(benchmark::State& state)
{
  const Crop& c = crop();
  hocp::HoCPComputer hc;
  hc.normalization.N = 100;
  hc.normalization.phi = c.diameter;
  hc.hocp.d = 256;
  hc.hocp.keep_members = state.range(0) != 0;
  for (auto _ : state) {
    hc.computeStride(view(c), 4);
    benchmark::DoNotOptimize(hc.patches().histograms.data());
  }
  double members = 0;
  for (std::size_t i = 0; i < hc.patches().n; ++i)
    members += hc.patches().member_count[i];
  state.counters["points"] = double(hc.cloud().u.size());
  state.counters["active"] = double(hc.lattice().size());
  state.counters["patches"] = double(hc.patches().n);
  state.counters["w"] = hc.window();
  state.counters["members_per_patch"] = members / double(std::max<std::size_t>(1, hc.patches().n));
}
BENCHMARK(BM_LatticeAndDescriptors)->Arg(0)->Arg(1)->ArgName("keep_members")->Unit(benchmark::kMillisecond);

// Option variants (no member lists): 0 default (d 256, cube, fixed r_max), 1 d = 128,
// 2 d = 512, 3 whole depth column, 4 farthest-member r_max (per-member path), 5 fixed window.
void BM_DescriptorOptions(benchmark::State& state)
{
  const Crop& c = crop();
  hocp::HoCPComputer hc;
  hc.normalization.N = 100;
  hc.normalization.phi = c.diameter;
  hc.hocp.keep_members = false;
  switch (state.range(0)) {
  case 1:
    hc.hocp.d = 128;
    break;
  case 2:
    hc.hocp.d = 512;
    break;
  case 3:
    hc.hocp.depth_range = hocp::DepthRange::Column;
    break;
  case 4:
    hc.hocp.r_max = hocp::RMaxMode::FarthestMember;
    break;
  case 5:
    hc.hocp.window = hocp::WindowMode::Fixed;
    break;
  default:
    break;
  }
  for (auto _ : state) {
    hc.computeStride(view(c), 4);
    benchmark::DoNotOptimize(hc.patches().histograms.data());
  }
  double members = 0;
  for (std::size_t i = 0; i < hc.patches().n; ++i)
    members += hc.patches().member_count[i];
  state.counters["members_per_patch"] = members / double(std::max<std::size_t>(1, hc.patches().n));
}
BENCHMARK(BM_DescriptorOptions)->DenseRange(0, 5)->ArgName("variant")->Unit(benchmark::kMillisecond);

// The first two steps alone: normalisation (with the depth gate) and the active lattice.
void BM_NormalizeAndLattice(benchmark::State& state)
{
  const Crop& c = crop();
  hocp::NormalizationOptions no;
  no.N = 100;
  no.phi = c.diameter;
  hocp::NormalizedCloud cloud;
  hocp::ActiveLattice lattice;
  for (auto _ : state) {
    hocp::normalize(view(c), no, cloud);
    lattice.build(cloud.u, no.N);
    benchmark::DoNotOptimize(lattice.indices().data());
  }
  state.counters["active"] = double(lattice.size());
}
BENCHMARK(BM_NormalizeAndLattice)->Unit(benchmark::kMillisecond);

// The first call at a new window size also builds its bin table.
void BM_BinTable(benchmark::State& state)
{
  for (auto _ : state) {
    hocp::HoCPExtractor ex;
    benchmark::DoNotOptimize(&ex.table(50, 100));
  }
}
BENCHMARK(BM_BinTable)->Unit(benchmark::kMillisecond);

struct FitInput {
  hocp::NormalizedCloud cloud;
  hocp::ActiveLattice lattice;
  std::vector<Eigen::Vector3f> normals;
};

const FitInput& fitInput()
{
  static const FitInput f = [] {
    FitInput f;
    const Crop& c = crop();
    hocp::NormalizationOptions no;
    no.N = 100;
    no.phi = c.diameter;
    hocp::normalize(view(c), no, f.cloud);
    f.lattice.build(f.cloud.u, 100);
    hocp::estimateOrganizedNormals(view(c), f.cloud, f.normals);
    return f;
  }();
  return f;
}

void reportFit(benchmark::State& state, const hocp::FitResult& r, const FitInput& f)
{
  state.counters["rms_error_cells"] = r.rms_error;
  state.counters["surface_rms_cells"] = r.surface_rms;
  state.counters["iterations"] = r.iterations;
  state.counters["constraints"] = double(r.constraints);
  state.counters["active"] = double(f.lattice.size());
}

void BM_FitMultilevel(benchmark::State& state)
{
  const FitInput& f = fitInput();
  hocp::FitResult r;
  for (auto _ : state) {
    r = hocp::fitMultilevel(f.lattice, f.cloud.u, f.normals);
    benchmark::DoNotOptimize(r.weights.data());
  }
  reportFit(state, r, f);
}
BENCHMARK(BM_FitMultilevel)->Unit(benchmark::kMillisecond);

void BM_FitLeastSquares(benchmark::State& state)
{
  const FitInput& f = fitInput();
  hocp::FitResult r;
  for (auto _ : state) {
    r = hocp::fitLeastSquares(f.lattice, f.cloud.u, f.normals);
    benchmark::DoNotOptimize(r.weights.data());
  }
  reportFit(state, r, f);
  state.counters["lscg_error"] = r.solver_error;
}
BENCHMARK(BM_FitLeastSquares)->Unit(benchmark::kMillisecond)->Iterations(2);

// Least squares warm-started from the multilevel weights.
void BM_FitLeastSquaresFromMultilevel(benchmark::State& state)
{
  const FitInput& f = fitInput();
  hocp::FitResult r;
  for (auto _ : state) {
    const hocp::FitResult m = hocp::fitMultilevel(f.lattice, f.cloud.u, f.normals);
    hocp::FitOptions o;
    o.initial_guess = &m.weights;
    r = hocp::fitLeastSquares(f.lattice, f.cloud.u, f.normals, o);
    benchmark::DoNotOptimize(r.weights.data());
  }
  reportFit(state, r, f);
  state.counters["lscg_error"] = r.solver_error;
}
BENCHMARK(BM_FitLeastSquaresFromMultilevel)->Unit(benchmark::kMillisecond)->Iterations(2);

} // namespace

BENCHMARK_MAIN();
