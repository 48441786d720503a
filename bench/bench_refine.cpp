// The refine module on one core (doc/refine.md): projective point-to-plane ICP of one
// hypothesis, the occlusion-aware score, and a pool of 24 candidates, on the LM-O driller
// (obj_000008, 4000 surface samples) rendered at 0.75 m on a table with the Linemod
// intrinsics, from starts 8 degrees and 1 cm off. The budget of issue 14: 2 ms per hypothesis.
// BM_PclPartsOneHypothesis is the same refinement made of PCL's own parts (the issue asked
// to try them first): CorrespondenceEstimationOrganizedProjection, a median-distance
// rejector and TransformationEstimationPointToPlaneLLS.
#include <hocp/refine/hypothesis_pool.h>
#include <hocp/render/rasterizer.h>

#include <benchmark/benchmark.h>
#include <pcl/point_types.h>
#include <pcl/registration/correspondence_estimation_organized_projection.h>
#include <pcl/registration/correspondence_rejection_median_distance.h>
#include <pcl/registration/transformation_estimation_point_to_plane_lls.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>

namespace {

struct Target {
  hocp::Intrinsics K = hocp::Intrinsics::linemod();
  hocp::DepthImage depth;
  hocp::SurfaceSamples samples;
  hocp::Pose truth;
  hocp::Box box;
  double diameter = 0;
  std::vector<hocp::Pose> starts;     // 24, 8 degrees and 1 cm off the truth
  std::vector<hocp::Pose> far_starts; // 24, 15 degrees and 0.1 d off (the basin's edge)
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
    t.truth.linear() =
        (Eigen::AngleAxisd(-2.0, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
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
    auto offsets = [&](double degrees, double metres) {
      std::vector<hocp::Pose> out;
      for (int i = 0; i < 24; ++i) {
        const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
        const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
        hocp::Pose p = t.truth;
        p.linear() = Eigen::AngleAxisd(degrees * M_PI / 180, axis).toRotationMatrix() * t.truth.linear();
        p.translation() += metres * dir;
        out.push_back(p);
      }
      return out;
    };
    t.starts = offsets(8, 0.01);
    t.far_starts = offsets(15, 0.1 * t.diameter);
    return t;
  }();
  return t;
}

/** ADD of `pose` against the truth over the samples, as a fraction of the diameter. */
double addError(const Target& t, const hocp::Pose& pose)
{
  double sum = 0;
  for (const auto& p : t.samples.points)
    sum += (pose * p.cast<double>() - t.truth * p.cast<double>()).norm();
  return sum / double(t.samples.points.size()) / t.diameter;
}

/** Starts that end within 0.02 d ADD, and the mean number of steps. */
void countRight(benchmark::State& state, int right, int steps)
{
  state.counters["right"] = benchmark::Counter(double(right), benchmark::Counter::kAvgIterations);
  state.counters["steps"] = benchmark::Counter(double(steps), benchmark::Counter::kAvgIterations);
}

void BM_RefineOneHypothesis(benchmark::State& state)
{
  const Target& t = target();
  std::size_t i = 0;
  int steps = 0, right = 0;
  for (auto _ : state) {
    const auto& starts = state.range(0) ? t.far_starts : t.starts;
    const auto r = hocp::refineProjective(t.samples, t.diameter, t.depth, t.K, t.box, starts[i++ % starts.size()]);
    steps += r.iterations;
    right += addError(t, r.pose) < 0.02;
    benchmark::DoNotOptimize(r);
  }
  countRight(state, right, steps);
}

/** PCL's parts for the same job. The pairs are found by projecting the posed model samples
 *  into the box's organized cloud (no k-d tree); the scene has no normals, so the roles are
 *  swapped for the point-to-plane step: the scene points move onto the posed model's
 *  tangent planes (model normals, as ours), and the pose takes the inverse. The same
 *  schedule as ours: 20 steps at most, pairs within 0.3 d x 0.7^step (at least 0.03 d),
 *  samples facing the camera, the same convergence test. */
struct PclPartsRefiner {
  pcl::PointCloud<pcl::PointNormal>::Ptr model{new pcl::PointCloud<pcl::PointNormal>};
  // The box, organized. PointNormal (normals unused) because PCL 1.13's
  // CorrespondenceEstimationBase does not compile for a source and target of other types.
  pcl::PointCloud<pcl::PointNormal>::Ptr scene{new pcl::PointCloud<pcl::PointNormal>};
  double diameter = 0;

  explicit PclPartsRefiner(const Target& t) : diameter(t.diameter)
  {
    for (std::size_t i = 0; i < t.samples.points.size(); ++i) {
      pcl::PointNormal q;
      q.getVector3fMap() = t.samples.points[i];
      q.getNormalVector3fMap() = t.samples.normals[i];
      model->push_back(q);
    }
    scene->width = std::uint32_t(t.box.width);
    scene->height = std::uint32_t(t.box.height);
    scene->is_dense = false;
    scene->resize(std::size_t(t.box.width) * std::size_t(t.box.height));
    for (int v = 0; v < t.box.height; ++v)
      for (int u = 0; u < t.box.width; ++u) {
        const float z = t.depth(t.box.x + u, t.box.y + v);
        pcl::PointNormal& p = scene->at(u, v);
        const float nan = std::numeric_limits<float>::quiet_NaN();
        p.getVector3fMap() = z > 0 ? Eigen::Vector3f(float((t.box.x + u - t.K.cx) * z / t.K.fx),
                                                     float((t.box.y + v - t.K.cy) * z / t.K.fy), z)
                                   : Eigen::Vector3f(nan, nan, nan);
        p.getNormalVector3fMap().setZero();
      }
  }

  hocp::Pose refine(const Target& t, hocp::Pose pose, int& steps) const
  {
    pcl::registration::CorrespondenceEstimationOrganizedProjection<pcl::PointNormal, pcl::PointNormal> pairing;
    pairing.setInputSource(model);
    pairing.setInputTarget(scene);
    pairing.setFocalLengths(float(t.K.fx), float(t.K.fy));
    pairing.setCameraCenters(float(t.K.cx - t.box.x), float(t.K.cy - t.box.y));
    pcl::registration::CorrespondenceRejectorMedianDistance rejector;
    rejector.setMedianFactor(3.0);
    pcl::registration::TransformationEstimationPointToPlaneLLS<pcl::PointNormal, pcl::PointNormal> step;
    pcl::PointCloud<pcl::PointNormal> posed;
    pcl::IndicesPtr facing(new pcl::Indices);
    const Eigen::Vector3d centre = [&] {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const auto& p : t.samples.points)
        c += p.cast<double>();
      return Eigen::Vector3d(c / double(t.samples.points.size()));
    }();
    for (steps = 0; steps < 20; ++steps) {
      const double max_distance = std::max(0.03, 0.3 * std::pow(0.7, steps)) * diameter;
      // Samples facing the camera at this pose (PCL's projection has no visibility test).
      const Eigen::Matrix4f T = pose.matrix().cast<float>();
      pcl::transformPointCloudWithNormals(*model, posed, T);
      facing->clear();
      for (std::size_t i = 0; i < posed.size(); ++i)
        if (posed[i].getNormalVector3fMap().dot(posed[i].getVector3fMap()) < 0)
          facing->push_back(int(i));
      pairing.setIndices(facing);
      pairing.setSourceTransformation(T);
      pairing.setDepthThreshold(float(max_distance));
      pcl::CorrespondencesPtr pairs(new pcl::Correspondences), kept(new pcl::Correspondences);
      pairing.determineCorrespondences(*pairs, max_distance);
      rejector.getRemainingCorrespondences(*pairs, *kept);
      if (kept->size() < 20)
        break;
      for (auto& c : *kept) // scene point -> posed model point
        std::swap(c.index_query, c.index_match);
      Eigen::Matrix4f scene_to_model;
      step.estimateRigidTransformation(*scene, posed, *kept, scene_to_model);
      const hocp::Pose update(scene_to_model.cast<double>().inverse());
      const hocp::Pose next = update * pose;
      const double moved = (next * centre - pose * centre).norm();
      const double turned = Eigen::AngleAxisd(next.rotation() * pose.rotation().transpose()).angle();
      pose = next;
      if (moved < 1e-4 * diameter && turned < 0.02 * M_PI / 180) {
        ++steps;
        break;
      }
    }
    return pose;
  }
};

void BM_PclPartsOneHypothesis(benchmark::State& state)
{
  const Target& t = target();
  const PclPartsRefiner refiner(t);
  std::size_t i = 0;
  int steps = 0, right = 0;
  for (auto _ : state) {
    int n = 0;
    const auto& starts = state.range(0) ? t.far_starts : t.starts;
    const hocp::Pose pose = refiner.refine(t, starts[i++ % starts.size()], n);
    steps += n;
    right += addError(t, pose) < 0.02;
    benchmark::DoNotOptimize(pose);
  }
  countRight(state, right, steps);
}
BENCHMARK(BM_PclPartsOneHypothesis)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond); // 0: near starts, 1: far
BENCHMARK(BM_RefineOneHypothesis)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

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
