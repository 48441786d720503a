// The forest pass of inference on one core (issue 16): HoCP features of a crop, packing its
// patches into the compact store, every patch down every tree, and the translation and
// rotation mean shift of the votes. The crop is iteration 0's: a cluttered view of the
// forest's own object (renderClutteredView: table, solids, an occluder hiding up to half,
// the Kinect model, a coarse box) at 0.8 m, with the Linemod intrinsics and stride 6.
//
// HOCP_BENCH_FOREST=path/obj_000005.ihf measures a real forest (N = 100, d = 256, depth 25:
// what LM-O runs); without it a quick demo forest is trained at startup, which is only good
// for checking that the cases run.
#include "../registration/src/patches_to_store.h"

#include <hocp/ml/mean_shift.h>
#include <hocp/registration/cluttered_views.h>
#include <hocp/registration/ihf.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/synthetic.h>
#include <hocp/render/view_sphere.h>

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <iostream>

namespace {

struct Setup {
  std::shared_ptr<const hocp::IhfModel> model;
  std::vector<Eigen::Vector3f> crop; // box-sized, camera frame
  hocp::Box box;
  int stride = 6;
};

const Setup& setup()
{
  static const Setup s = [] {
    Setup s;
    if (const char* path = std::getenv("HOCP_BENCH_FOREST")) {
      s.model = hocp::IhfModel::load(path);
    }
    else {
      std::cerr << "bench_forest: HOCP_BENCH_FOREST is not set; training a quick demo forest\n";
      s.model = hocp::trainIhf(hocp::makeDemoObject(), hocp::IhfTrainingOptions::quick(0.8));
    }
    const hocp::IhfModel& m = *s.model;
    const hocp::Intrinsics K = hocp::Intrinsics::linemod();
    hocp::ClutterSpec spec;
    spec.diameter = m.info.diameter;
    spec.centre = m.info.centre;
    spec.floor_z = double(m.fromCloud() ? m.cloud.bounds().min().z() : m.mesh.bounds().min().z());
    spec.max_hidden = 0.5;
    const hocp::Pose T = hocp::lookAtPose(Eigen::Vector3d(0.3, -0.8, 0.6).normalized(), 0.8, 10, m.info.centre);
    hocp::ClutteredView view;
    const auto renderer = m.renderer(K);
    for (std::uint64_t seed = 1; !hocp::renderClutteredView(*renderer, T, K, spec, seed, view); ++seed)
      if (seed > 20)
        throw std::runtime_error("bench_forest: the object is not in view");
    s.box = view.box;
    s.crop = hocp::depthToPoints(view.depth, K, view.box);
    return s;
  }();
  return s;
}

/** Iteration 0's features and query store, as inference makes them. */
struct Query {
  hocp::HoCPComputer computer;
  hocp::ml::PatchStore store;
  hocp::detail::PatchPacker packer;
  std::vector<int> ids;

  explicit Query(const Setup& s)
  {
    const hocp::IhfModel& m = *s.model;
    computer.normalization.N = m.options.N;
    computer.normalization.phi = m.info.diameter;
    computer.normalization.depth_gate = true;
    computer.hocp = m.options.hocp;
    computer.hocp.keep_members = true;
    store = hocp::ml::PatchStore(m.forest.templates().dims(), m.forest.templates().grid());
    features(s);
    pack();
  }
  void features(const Setup& s)
  {
    computer.computeStride(hocp::PointsView::of(s.crop, s.box.width, s.box.height), s.stride);
  }
  void pack()
  {
    store.clear();
    packer.add(computer.patches(), computer.extractor(), computer.normalization.N, store, ids);
  }
};

void BM_Features(benchmark::State& state)
{
  const Setup& s = setup();
  Query q(s);
  for (auto _ : state)
    q.features(s);
  state.counters["patches"] = double(q.computer.patches().n);
}
BENCHMARK(BM_Features)->Unit(benchmark::kMillisecond);

void BM_PackPatches(benchmark::State& state)
{
  const Setup& s = setup();
  Query q(s);
  for (auto _ : state)
    q.pack();
  std::size_t entries = q.store.entries().size(), members = 0;
  for (std::size_t i = 0; i < q.store.size(); ++i)
    members += q.store.memberCount(int(i));
  const auto& runs = q.computer.patches().run_begin;
  state.counters["runs/patch"] = double(runs.back()) / double(std::max<std::size_t>(1, q.store.size()));
  state.counters["patches"] = double(q.store.size());
  state.counters["members/patch"] = double(members) / double(std::max<std::size_t>(1, q.store.size()));
  state.counters["entries/patch"] = double(entries) / double(std::max<std::size_t>(1, q.store.size()));
}
BENCHMARK(BM_PackPatches)->Unit(benchmark::kMillisecond);

void BM_Trees(benchmark::State& state)
{
  const Setup& s = setup();
  Query q(s);
  std::vector<const hocp::ml::Leaf*> leaves;
  std::size_t votes = 0;
  for (auto _ : state) {
    votes = 0;
    for (int id : q.ids)
      if (id >= 0) {
        s.model->forest.leaves(q.store, id, leaves);
        for (const auto* leaf : leaves)
          votes += leaf->votes.size();
      }
  }
  state.counters["votes"] = double(votes);
}
BENCHMARK(BM_Trees)->Unit(benchmark::kMillisecond);

/** The votes of iteration 0, as inference casts them (centres in the crop's camera frame). */
struct Votes {
  std::vector<Eigen::Vector3f> centres;
  std::vector<Eigen::Quaternionf> rotations;
  std::vector<float> weights;
};

const Votes& votes()
{
  static const Votes v = [] {
    const Setup& s = setup();
    Query q(s);
    Votes v;
    std::vector<const hocp::ml::Leaf*> leaves;
    for (std::size_t i = 0; i < q.ids.size(); ++i) {
      if (q.ids[i] < 0)
        continue;
      const Eigen::Vector3f p = s.crop[std::size_t(q.computer.centreInputs()[i])];
      s.model->forest.leaves(q.store, q.ids[i], leaves);
      for (const auto* leaf : leaves)
        for (const auto& vote : leaf->votes) {
          v.centres.push_back(p + vote.offset);
          v.rotations.push_back(vote.rotation);
          v.weights.push_back(leaf->weight * leaf->foreground);
        }
    }
    return v;
  }();
  return v;
}

void BM_TranslationModes(benchmark::State& state)
{
  const Votes& v = votes();
  hocp::ml::MeanShiftOptions ts;
  ts.sigma = hocp::IhfOptions{}.translation_sigma * setup().model->info.diameter;
  ts.max_seeds = 16;
  for (auto _ : state)
    benchmark::DoNotOptimize(hocp::ml::translationModes(v.centres, v.weights, ts));
  state.counters["votes"] = double(v.centres.size());
}
BENCHMARK(BM_TranslationModes)->Unit(benchmark::kMillisecond);

void BM_RotationModes(benchmark::State& state)
{
  const Votes& v = votes();
  hocp::ml::MeanShiftOptions rs;
  rs.sigma = hocp::IhfOptions{}.rotation_sigma_deg * M_PI / 180.0;
  rs.max_seeds = 12;
  // At most 4000 votes near a centre reach the rotation search in inference.
  const std::size_t n = std::min<std::size_t>(4000, v.rotations.size());
  const std::vector<Eigen::Quaternionf> r(v.rotations.begin(), v.rotations.begin() + long(n));
  const std::vector<float> w(v.weights.begin(), v.weights.begin() + long(n));
  for (auto _ : state)
    benchmark::DoNotOptimize(hocp::ml::rotationModes(r, w, rs));
}
BENCHMARK(BM_RotationModes)->Unit(benchmark::kMillisecond);

} // namespace

BENCHMARK_MAIN();
