// What pcl::IterativeHoughForestRegistration::align() costs over the core estimator it wraps
// (issue 16: at most 5%), on a rendered 640 x 480 scene with a forest trained at startup
// (a small one: the overhead is what is measured, not the forest). Each align() is given
// the target again, as a new frame would be: before the k-d tree became lazy, that built a
// tree over the whole cloud every time. Refinement is off in both, so the same work is done.
#include <hocp/registration/ihf_registration.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include <benchmark/benchmark.h>

#include <memory>

namespace {

struct Setup {
  std::shared_ptr<const hocp::IhfModel> forest;
  std::unique_ptr<hocp::ClutteredScene> scene;
  pcl::PointCloud<pcl::PointXYZ>::Ptr target;
  pcl::PointCloud<pcl::PointXYZ>::Ptr source{new pcl::PointCloud<pcl::PointXYZ>};
  std::vector<Eigen::Vector3f> points; // the target's, for the core estimator
};

const Setup& setup()
{
  static const Setup s = [] {
    Setup s;
    const hocp::Mesh object = hocp::makeDemoObject();
    hocp::IhfTrainingOptions o = hocp::IhfTrainingOptions::quick(0.8);
    o.views.rolls_deg = {-20, 0, 20};
    o.scales = {1.0, 1.41};
    o.patches_per_view = 30;
    s.forest = hocp::trainIhf(object, o);
    hocp::ClutteredSceneOptions so;
    so.seed = 3;
    s.scene = hocp::makeClutteredScene(object, so);
    s.target = hocp::depthToCloud(s.scene->depth, s.scene->K);
    for (const auto& v : object.vertices)
      s.source->push_back(pcl::PointXYZ(v.x(), v.y(), v.z()));
    for (const auto& p : *s.target)
      s.points.emplace_back(p.x, p.y, p.z);
    return s;
  }();
  return s;
}

void BM_CoreEstimate(benchmark::State& state)
{
  const Setup& s = setup();
  const hocp::IhfEstimator estimator(s.forest);
  const auto view = hocp::PointsView::of(s.points, int(s.target->width), int(s.target->height));
  for (auto _ : state)
    benchmark::DoNotOptimize(estimator.estimate(view, s.scene->K, s.scene->object_box));
}
BENCHMARK(BM_CoreEstimate)->Unit(benchmark::kMillisecond);

/** Arg 0: as the library is; 1: with PCL's own (eager) k-d tree on the target, as it was. */
void BM_AlignANewFrame(benchmark::State& state)
{
  const Setup& s = setup();
  pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ> ihf;
  if (state.range(0) == 1)
    ihf.setSearchMethodTarget(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  ihf.setForest(s.forest);
  ihf.setRefinement(false);
  ihf.setIntrinsics(s.scene->K);
  ihf.setBox(s.scene->object_box);
  ihf.setInputSource(s.source);
  pcl::PointCloud<pcl::PointXYZ> aligned;
  for (auto _ : state) {
    ihf.setInputTarget(s.target); // a new frame
    ihf.align(aligned);
    benchmark::DoNotOptimize(aligned);
  }
}
BENCHMARK(BM_AlignANewFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

} // namespace

BENCHMARK_MAIN();
