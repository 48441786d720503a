// Views per second of the software renderer: LM-O driller (obj_000008) at 640x480, on
// one core, over a level-2 view sphere at 0.75 m.
#include <hocp/render/rasterizer.h>
#include <hocp/render/view_sphere.h>

#include <benchmark/benchmark.h>

#include <cstdlib>

namespace {

void BM_RenderDrillerViews(benchmark::State& state)
{
  const char* env = std::getenv("HOCP_SHARED_DATA");
  const std::string data = env ? env : HOCP_SHARED_DATA;
  const hocp::Mesh mesh = hocp::loadMesh(data + "/lmo/models/obj_000008.ply", hocp::LengthUnit::Millimetres);
  hocp::ViewSphereOptions vo;
  vo.level = 2;
  vo.radii = {0.75};
  const auto views = hocp::sampleViewSphere(vo);
  const hocp::DepthRenderer renderer(hocp::Intrinsics::linemod());
  hocp::DepthImage depth;
  std::size_t k = 0;
  for (auto _ : state) {
    renderer.render({hocp::RenderItem{&mesh, views[k++ % views.size()].object_to_camera, 1}}, depth);
    benchmark::DoNotOptimize(depth.data.data());
  }
  state.counters["views_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = double(mesh.triangles.size());
}
BENCHMARK(BM_RenderDrillerViews)->Unit(benchmark::kMillisecond)->UseRealTime();

} // namespace

BENCHMARK_MAIN();
