// The refine module on one core (doc/refine.md): projective point-to-plane ICP of one
// hypothesis, the occlusion-aware score, and a pool of 24 candidates, on the LM-O driller
// (obj_000008, 4000 surface samples) rendered at 0.75 m on a table with the Linemod
// intrinsics, from starts 8 degrees and 1 cm off. The budget of issue 14: 2 ms per hypothesis.
#include <hocp/refine/hypothesis_pool.h>
#include <hocp/render/rasterizer.h>

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include <cstdlib>
#include <random>

namespace {

struct Target {
  hocp::Intrinsics K = hocp::Intrinsics::linemod();
  hocp::DepthImage depth;
  hocp::SurfaceSamples samples;
  hocp::Pose truth;
  hocp::Box box;
  double diameter = 0;
  std::vector<hocp::Pose> starts; // 24, 8 degrees and 1 cm off the truth
};

const Target& target()
{
  static const Target t = [] {
    Target t;
    const char* env = std::getenv("HOCP_SHARED_DATA");
    const std::string data = env ? env : HOCP_SHARED_DATA;
    const hocp::Mesh mesh = hocp::loadMesh(data + "/lmo/models/obj_000008.ply", hocp::LengthUnit::Millimetres);
    t.diameter = mesh.diameter();
    t.samples = hocp::sampleSurface(mesh, 4000, 1);
    t.truth.setIdentity();
    t.truth.linear() = (Eigen::AngleAxisd(-2.0, Eigen::Vector3d::UnitX()) *
                        Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ())).toRotationMatrix();
    t.truth.translation() = Eigen::Vector3d(0.02, -0.01, 0.75);
    const hocp::DepthRenderer renderer(t.K);
    hocp::LabelImage labels;
    renderer.render({hocp::RenderItem{&mesh, t.truth, 1}}, t.depth, &labels);
    int x0 = t.K.width, y0 = t.K.height, x1 = -1, y1 = -1;
    for (int y = 0; y < t.K.height; ++y)
      for (int x = 0; x < t.K.width; ++x)
        if (labels(x, y)) {
          x0 = std::min(x0, x);
          y0 = std::min(y0, y);
          x1 = std::max(x1, x);
          y1 = std::max(y1, y);
        }
    const int mx = (x1 - x0) / 10, my = (y1 - y0) / 10;
    t.box = hocp::Box{x0 - mx, y0 - my, x1 - x0 + 2 * mx, y1 - y0 + 2 * my};
    // The table behind the object: every empty pixel at 0.9 m.
    for (auto& z : t.depth.data)
      if (!(z > 0))
        z = 0.9f;
    std::mt19937 rng(5);
    std::normal_distribution<double> n(0, 1);
    for (int i = 0; i < 24; ++i) {
      const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
      const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
      hocp::Pose p = t.truth;
      p.linear() = Eigen::AngleAxisd(8 * M_PI / 180, axis).toRotationMatrix() * t.truth.linear();
      p.translation() += 0.01 * dir;
      t.starts.push_back(p);
    }
    return t;
  }();
  return t;
}

void BM_RefineOneHypothesis(benchmark::State& state)
{
  const Target& t = target();
  std::size_t i = 0;
  int steps = 0;
  for (auto _ : state) {
    const auto r = hocp::refineProjective(t.samples, t.diameter, t.depth, t.K, t.box, t.starts[i++ % t.starts.size()]);
    steps += r.iterations;
    benchmark::DoNotOptimize(r);
  }
  state.counters["steps"] = benchmark::Counter(double(steps), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_RefineOneHypothesis)->Unit(benchmark::kMillisecond);

void BM_ScoreOneHypothesis(benchmark::State& state)
{
  const Target& t = target();
  for (auto _ : state)
    benchmark::DoNotOptimize(hocp::scoreOcclusionAware(t.samples, t.diameter, t.depth, t.K, t.box, t.truth));
}
BENCHMARK(BM_ScoreOneHypothesis)->Unit(benchmark::kMillisecond);

void BM_PoolOf24(benchmark::State& state)
{
  const Target& t = target();
  hocp::PoolOptions o;
  o.merge_translation = 0; // refine all 24 (the starts are near-duplicates)
  for (auto _ : state)
    benchmark::DoNotOptimize(hocp::refinePool(t.samples, t.diameter, t.depth, t.K, t.box, t.starts, o));
}
BENCHMARK(BM_PoolOf24)->Unit(benchmark::kMillisecond);

} // namespace

BENCHMARK_MAIN();
