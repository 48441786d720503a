// pcl::IterativeHoughForestRegistration as a drop-in pcl::Registration: align(), the
// guess, failure reporting, and an ICP chained after it.
#include <hocp/registration/ihf_registration.h>
#include <hocp/registration/projective_icp_registration.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include "test_util.h"

#include <pcl/common/io.h>
#include <pcl/common/transforms.h>
#include <pcl/registration/icp.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <thread>

using namespace hocp;

namespace {

std::shared_ptr<IhfModel> smallForest()
{
  // The quick configuration, made smaller still: this test needs one good pose only.
  IhfTrainingOptions o = IhfTrainingOptions::quick(0.8);
  o.views.rolls_deg = {-20, 0, 20};
  o.scales = {1.0, 1.41};
  o.patches_per_view = 30;
  o.forest.max_depth = 16;
  o.forest.templates = 10;
  o.forest.thresholds = 15;
  return trainIhf(makeDemoObject(), o);
}

// Area-uniform surface samples of a mesh (model frame).
pcl::PointCloud<pcl::PointXYZ>::Ptr surfaceSamples(const Mesh& m, int n)
{
  const SurfaceSamples s = sampleSurface(m, n, 1);
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  for (const auto& p : s.points)
    cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  return cloud;
}

// Their normals: the source normals of pcl::ProjectiveIcpRegistration.
pcl::PointCloud<pcl::Normal>::Ptr surfaceNormals(const Mesh& m, int n)
{
  const SurfaceSamples s = sampleSurface(m, n, 1);
  auto cloud = std::make_shared<pcl::PointCloud<pcl::Normal>>();
  for (const auto& v : s.normals)
    cloud->push_back(pcl::Normal(v.x(), v.y(), v.z()));
  return cloud;
}

double rotationErrorDeg(const Eigen::Matrix4f& T, const Pose& gt)
{
  return hocp::test::rotationErrorDeg(Pose(T.cast<double>()), gt);
}

double translationError(const Eigen::Matrix4f& T, const Pose& gt)
{
  return (T.block<3, 1>(0, 3).cast<double>() - gt.translation()).norm();
}

// PCL's fitness score worked out directly: the mean, over the source moved by T, of the
// squared distance to its nearest finite target point.
double meanSquaredDistance(const pcl::PointCloud<pcl::PointXYZ>& source, const Eigen::Matrix4f& T,
                           const pcl::PointCloud<pcl::PointXYZ>& target)
{
  double sum = 0;
  for (const auto& p : source) {
    const Eigen::Vector3f q = (T * p.getVector4fMap()).head<3>();
    double best = std::numeric_limits<double>::infinity();
    for (const auto& t : target)
      if (std::isfinite(t.z))
        best = std::min(best, double((t.getVector3fMap() - q).squaredNorm()));
    sum += best;
  }
  return sum / double(source.size());
}

} // namespace

TEST(PclRegistration, DropInForIcpAndChainsIcpAfterIt)
{
  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = 3;
  so.table = false;
  so.distractors = 0;
  so.occluder = false;
  const auto scene = makeClutteredScene(object, so);
  const auto target = depthToCloud(scene->depth, scene->K); // organized, NaN background
  const auto source = surfaceSamples(object, 3000);

  pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ> ihf;
  pcl::PointCloud<pcl::PointXYZ> aligned;
  ihf.setInputSource(source);
  ihf.setInputTarget(target);
  // Without a forest: not converged, a reason, no crash.
  ihf.align(aligned);
  EXPECT_FALSE(ihf.hasConverged());
  EXPECT_NE(ihf.getFailureReason().find("no forest"), std::string::npos);

  ihf.setForest(smallForest());
  ihf.setBox(scene->object_box);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasConverged()) << ihf.getFailureReason();
  EXPECT_EQ(aligned.size(), source->size());
  const Eigen::Matrix4f T = ihf.getFinalTransformation();
  EXPECT_LT(translationError(T, scene->object_pose), 0.02);
  // Refined by default: the pool's best is the output, its members ranked by their score,
  // and the pool has the depth seeds' hypotheses (they only pay when it is refined). The
  // refinement iterations are held back until iteration 0's refined pool scores low; in
  // full view it fits, so they do not run.
  EXPECT_EQ(ihf.getOptions().depth_seeds, hocp::kRefinedDepthSeeds);
  EXPECT_EQ(ihf.getOptions().iterate_below, hocp::kRefinedIterateBelow);
  EXPECT_EQ(ihf.getResult().stop, hocp::IhfStop::HeldBack);
  EXPECT_EQ(ihf.getResult().iterations.size(), 1u);
  ASSERT_FALSE(ihf.getPool().empty());
  EXPECT_TRUE(ihf.getPool().front().pose.matrix().cast<float>() == T);
  EXPECT_EQ(ihf.getScore(), ihf.getPool().front().score.score);
  for (std::size_t i = 1; i < ihf.getPool().size(); ++i)
    EXPECT_GE(ihf.getPool()[i - 1].score.score, ihf.getPool()[i].score.score);
  EXPECT_LT(translationError(T, scene->object_pose), 0.005) << "the refined pose";
  // align() built no k-d tree on the target (it never searches it); getFitnessScore()
  // builds it when asked, through a pcl::Registration reference too, and answers as
  // PCL's: the mean squared distance of the aligned source to the target (the object's
  // back has no scene point near it, so not zero).
  auto* tree = dynamic_cast<hocp::detail::KdTreeOnFirstSearch<pcl::PointXYZ>*>(ihf.getSearchMethodTarget().get());
  ASSERT_NE(tree, nullptr);
  EXPECT_FALSE(tree->built());
  pcl::Registration<pcl::PointXYZ, pcl::PointXYZ>& as_pcl = ihf;
  const double fitness = as_pcl.getFitnessScore();
  EXPECT_TRUE(tree->built());
  EXPECT_NEAR(fitness, meanSquaredDistance(*source, T, *target), 1e-9);
  // The estimator is kept between calls (the same pose again) and follows a change of k.
  ihf.align(aligned);
  EXPECT_TRUE(ihf.getFinalTransformation() == T);
  hocp::IhfOptions always_iterate = ihf.getOptions();
  always_iterate.iterate_below = 1.0; // every pool scores below 1: the iterations run
  ihf.setOptions(always_iterate);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasConverged());
  EXPECT_EQ(ihf.getResult().iterations.size(), std::size_t(ihf.getOptions().iterations + 1));
  ihf.setIterations(1);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasConverged());
  EXPECT_EQ(ihf.getResult().iterations.size(), 2u);
  // PCL's maximum iterations are k, also set through a pcl::Registration reference, and a
  // visualiser registered as for ICP sees each iteration's hypothesis.
  as_pcl.setMaximumIterations(2);
  EXPECT_EQ(as_pcl.getMaximumIterations(), 2);
  std::vector<Eigen::Vector3f> first_points; // of each cloud the visualiser got
  std::function<void(const pcl::PointCloud<pcl::PointXYZ>&, const pcl::Indices&, const pcl::PointCloud<pcl::PointXYZ>&,
                     const pcl::Indices&)>
      watch = [&](const auto& cloud, const auto&, const auto&, const auto&) {
        first_points.push_back(cloud[0].getVector3fMap());
      };
  ASSERT_TRUE(as_pcl.registerVisualizationCallback(watch)); // (PCL calls it once here)
  ihf.setRefinement(false);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasConverged());
  ASSERT_EQ(ihf.getResult().iterations.size(), 3u);
  ASSERT_EQ(first_points.size(), 4u);
  for (std::size_t k = 0; k < 3; ++k) {
    const Eigen::Vector3f expected =
        (ihf.getResult().iterations[k].pose * (*source)[0].getVector3fMap().cast<double>()).cast<float>();
    EXPECT_LT((first_points[k + 1] - expected).norm(), 1e-6f) << "iteration " << k;
  }
  ihf.setRefinement(true);
  ihf.setIterations(hocp::IhfOptions{}.iterations);
  // Every pool scores below 1: with seed_below = 1 the refinement votes the seeds.
  hocp::IhfOptions always_seed = ihf.getOptions();
  always_seed.seed_below = 1.0;
  ihf.setOptions(always_seed);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasConverged());
  EXPECT_GT(ihf.getResult().seconds_seeds, 0);
  // Without the refinement: the forest's own pose, no pool, and no depth seeds voted.
  ihf.setRefinement(false);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasConverged());
  EXPECT_TRUE(ihf.getPool().empty());
  EXPECT_EQ(ihf.getResult().seconds_seeds, 0);
  EXPECT_TRUE(ihf.getFinalTransformation() == ihf.getResult().pose.matrix().cast<float>());
  ihf.setRefinement(true);

  // The user's ICP, started from the forest's pose.
  pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
  pcl::PointCloud<pcl::PointXYZ>::Ptr object_points(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : *target)
    if (std::isfinite(p.z))
      object_points->push_back(p);
  // ICP from scene to model (the model's unseen back attracts nothing), then invert.
  icp.setInputSource(object_points);
  icp.setInputTarget(source);
  icp.setMaxCorrespondenceDistance(0.02);
  icp.setMaximumIterations(50);
  pcl::PointCloud<pcl::PointXYZ> refined;
  icp.align(refined, T.inverse());
  ASSERT_TRUE(icp.hasConverged());
  const Eigen::Matrix4f T_icp = icp.getFinalTransformation().inverse();
  EXPECT_LT(translationError(T_icp, scene->object_pose), 0.005);

  // No box: the guess localises the object (its projection is the box).
  ihf.clearBox();
  ihf.align(aligned, T);
  ASSERT_TRUE(ihf.hasConverged()) << ihf.getFailureReason();
  EXPECT_LT(translationError(ihf.getFinalTransformation(), scene->object_pose), 0.02);

  // The identity is a guess too, as for ICP (align() without one passes it): a source
  // already in the camera frame (the model at the truth) localises the object with no box,
  // and one that the identity puts 3 m to the side gives a box outside the image, which
  // is refused by name, rather than the whole image.
  pcl::PointCloud<pcl::PointXYZ>::Ptr posed(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::transformPointCloud(*source, *posed, Eigen::Matrix4f(scene->object_pose.matrix().cast<float>()));
  ihf.setInputSource(posed);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasConverged()) << ihf.getFailureReason();
  EXPECT_LT(translationError(ihf.getFinalTransformation(), scene->object_pose), 0.02);
  pcl::PointCloud<pcl::PointXYZ>::Ptr aside(new pcl::PointCloud<pcl::PointXYZ>(*posed));
  for (auto& p : *aside)
    p.x += 3.0f;
  ihf.setInputSource(aside);
  ihf.align(aligned);
  EXPECT_FALSE(ihf.hasConverged());
  EXPECT_NE(ihf.getFailureReason().find("the box"), std::string::npos) << ihf.getFailureReason();
  ihf.setInputSource(source);

  // An unorganized target is refused with a reason.
  pcl::PointCloud<pcl::PointXYZ>::Ptr flat(new pcl::PointCloud<pcl::PointXYZ>(*object_points));
  ihf.setInputTarget(flat);
  ihf.setBox(scene->object_box);
  ihf.align(aligned);
  EXPECT_FALSE(ihf.hasConverged());
  EXPECT_NE(ihf.getFailureReason().find("organized"), std::string::npos);
}

TEST(PclRegistration, SeveralRegistrationsInParallelThreadsShareOneForestAndGiveTheSequentialPoses)
{
  // One loaded forest, read-only, behind registrations with different options, each run
  // once on the calling thread and once in a thread of its own at the same time as the others.
  const std::shared_ptr<const IhfModel> forest = smallForest();
  const Mesh object = makeDemoObject();
  const auto source = surfaceSamples(object, 2000);
  struct Job {
    std::unique_ptr<ClutteredScene> scene;
    pcl::PointCloud<pcl::PointXYZ>::Ptr target;
    IhfOptions options;
  };
  std::vector<Job> jobs;
  for (int s = 1; s <= 4; ++s) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(s);
    Job j;
    j.scene = makeClutteredScene(object, so);
    j.target = depthToCloud(j.scene->depth, j.scene->K);
    j.options.iterations = 1 + s % 3;
    j.options.output_best = s % 2 == 0;
    jobs.push_back(std::move(j));
  }
  struct Outcome {
    bool converged = false;
    Eigen::Matrix4f T = Eigen::Matrix4f::Zero();
    std::string reason;
  };
  auto run = [&](const Job& j) {
    pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ> ihf;
    ihf.setForest(forest);
    ihf.setOptions(j.options);
    ihf.setInputSource(source);
    ihf.setInputTarget(j.target);
    ihf.setBox(j.scene->object_box);
    pcl::PointCloud<pcl::PointXYZ> aligned;
    ihf.align(aligned);
    return Outcome{ihf.hasConverged(), ihf.getFinalTransformation(), ihf.getFailureReason()};
  };
  std::vector<Outcome> sequential, parallel(jobs.size());
  for (const auto& j : jobs)
    sequential.push_back(run(j));
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < jobs.size(); ++i)
    threads.emplace_back([&, i] { parallel[i] = run(jobs[i]); });
  for (auto& t : threads)
    t.join();
  int converged = 0;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    EXPECT_EQ(sequential[i].converged, parallel[i].converged) << "scene " << i;
    EXPECT_EQ(sequential[i].reason, parallel[i].reason) << "scene " << i;
    EXPECT_TRUE(sequential[i].T == parallel[i].T) << "scene " << i << ": the parallel pose differs";
    converged += sequential[i].converged;
  }
  // Equal failures would prove little: most of these scenes register.
  EXPECT_GE(converged, 3);
}

// setNumberOfThreads(), as PCL's OMP classes take it: the same transformation for one
// thread, two, and every core (0), refinement on.
TEST(PclRegistration, NumberOfThreadsChangesNoPose)
{
  const std::shared_ptr<const IhfModel> forest = smallForest();
  const Mesh object = makeDemoObject();
  const auto source = surfaceSamples(object, 2000);
  ClutteredSceneOptions so; // the drop-in test's plain scene: this small forest registers it
  so.seed = 3;
  so.table = false;
  so.distractors = 0;
  so.occluder = false;
  const auto scene = makeClutteredScene(object, so);
  const auto target = depthToCloud(scene->depth, scene->K);
  auto run = [&](unsigned int threads) {
    pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ> ihf;
    ihf.setForest(forest);
    ihf.setNumberOfThreads(threads);
    EXPECT_EQ(ihf.getOptions().threads, int(threads));
    ihf.setInputSource(source);
    ihf.setInputTarget(target);
    ihf.setBox(scene->object_box);
    pcl::PointCloud<pcl::PointXYZ> aligned;
    ihf.align(aligned);
    EXPECT_TRUE(ihf.hasConverged()) << ihf.getFailureReason();
    return Eigen::Matrix4f(ihf.getFinalTransformation());
  };
  const Eigen::Matrix4f one = run(1);
  EXPECT_TRUE(one == run(2));
  EXPECT_TRUE(one == run(0));
  EXPECT_LT(translationError(one, scene->object_pose), 0.005) << "a right pose, not three equal wrong ones";
}

// hasConverged() as ICP's: the k iterations ran (CONVERGENCE_CRITERIA_ITERATIONS; a failure
// with setFailureAfterMaximumIterations) or the crop settled (..._TRANSFORM); the forest's
// own success is hasFoundPose(). A coloured target gives the same pose as its x, y, z.
TEST(PclRegistration, ConvergesAsIcpDoesAndTakesColouredClouds)
{
  using Ihf = pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ>;
  const std::shared_ptr<const IhfModel> forest = smallForest();
  const Mesh object = makeDemoObject();
  const auto source = surfaceSamples(object, 2000);
  ClutteredSceneOptions so;
  so.seed = 3;
  so.distractors = 0;
  so.occluder = false; // the table stays: clutter removal after iteration 0 drops it
  const auto scene = makeClutteredScene(object, so);
  const auto target = depthToCloud(scene->depth, scene->K);
  Ihf ihf;
  pcl::PointCloud<pcl::PointXYZ> aligned;
  ihf.setInputSource(source);
  ihf.setInputTarget(target);
  ihf.align(aligned); // no forest
  EXPECT_FALSE(ihf.hasFoundPose());
  EXPECT_FALSE(ihf.hasConverged());
  EXPECT_EQ(ihf.getConvergenceState(), Ihf::ConvergenceState::CONVERGENCE_CRITERIA_NOT_CONVERGED);

  ihf.setForest(forest);
  ihf.setBox(scene->object_box);
  ihf.setRefinement(false);
  ihf.setIterations(1);
  ihf.align(aligned);
  ASSERT_TRUE(ihf.hasFoundPose()) << ihf.getFailureReason();
  ASSERT_EQ(ihf.getResult().stop, IhfStop::Iterations) << "the table's removal changes the crop";
  EXPECT_EQ(ihf.getResult().iterations.size(), 2u);
  EXPECT_EQ(ihf.getConvergenceState(), Ihf::ConvergenceState::CONVERGENCE_CRITERIA_ITERATIONS);
  EXPECT_TRUE(ihf.hasConverged());
  EXPECT_TRUE(ihf.getFailureReason().empty()) << ihf.getFailureReason();
  const Eigen::Matrix4f pose = ihf.getFinalTransformation();
  EXPECT_LT(translationError(pose, scene->object_pose), 0.02);

  // An empty model cloud: no pose, and the failure says what to give.
  Ihf empty;
  empty.setForest(forest);
  empty.setBox(scene->object_box);
  empty.setInputSource(std::make_shared<pcl::PointCloud<pcl::PointXYZ>>());
  empty.setInputTarget(target);
  empty.align(aligned);
  EXPECT_FALSE(empty.hasFoundPose());
  EXPECT_NE(empty.getFailureReason().find("source (model) cloud is empty"), std::string::npos)
      << empty.getFailureReason();

  // As ICP with failure after the maximum iterations: not converged, the same pose.
  ihf.setFailureAfterMaximumIterations(true);
  ihf.align(aligned);
  EXPECT_TRUE(ihf.hasFoundPose());
  EXPECT_FALSE(ihf.hasConverged());
  EXPECT_EQ(ihf.getConvergenceState(), Ihf::ConvergenceState::CONVERGENCE_CRITERIA_FAILURE_AFTER_MAX_ITERATIONS);
  EXPECT_NE(ihf.getFailureReason().find("maximum 1 iterations"), std::string::npos) << ihf.getFailureReason();
  EXPECT_TRUE(ihf.getFinalTransformation() == pose);

  // Every change counts as settled (converge_fraction 1): converged after iteration 0, the
  // later iterations its copies; the criterion that held is the transform's, so it is
  // converged with failure after the maximum iterations too.
  IhfOptions settled = ihf.getOptions();
  settled.converge_fraction = 1;
  settled.iterations = 3;
  ihf.setOptions(settled);
  ihf.align(aligned);
  EXPECT_EQ(ihf.getResult().stop, IhfStop::Converged);
  EXPECT_EQ(ihf.getConvergenceState(), Ihf::ConvergenceState::CONVERGENCE_CRITERIA_TRANSFORM);
  EXPECT_TRUE(ihf.hasConverged());
  ASSERT_EQ(ihf.getResult().iterations.size(), 4u);
  for (std::size_t k = 1; k < 4; ++k)
    EXPECT_TRUE(ihf.getResult().iterations[k].pose.matrix() == ihf.getResult().iterations[0].pose.matrix());

  // A coloured target (and source): the same pose as from its x, y, z.
  ihf.setOptions(IhfOptions{});
  ihf.setIterations(1);
  ihf.setFailureAfterMaximumIterations(false);
  ihf.align(aligned);
  const Eigen::Matrix4f plain = ihf.getFinalTransformation();
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr coloured(new pcl::PointCloud<pcl::PointXYZRGB>);
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr coloured_source(new pcl::PointCloud<pcl::PointXYZRGB>);
  pcl::copyPointCloud(*target, *coloured);
  pcl::copyPointCloud(*source, *coloured_source);
  for (auto& p : *coloured)
    p.r = 30, p.g = 140, p.b = 220;
  pcl::IterativeHoughForestRegistration<pcl::PointXYZRGB, pcl::PointXYZRGB> rgb;
  rgb.setForest(forest);
  rgb.setBox(scene->object_box);
  rgb.setRefinement(false);
  rgb.setIterations(1);
  rgb.setInputSource(coloured_source);
  rgb.setInputTarget(coloured);
  pcl::PointCloud<pcl::PointXYZRGB> rgb_aligned;
  rgb.align(rgb_aligned);
  ASSERT_TRUE(rgb.hasConverged()) << rgb.getFailureReason();
  EXPECT_TRUE(rgb.getFinalTransformation() == plain);
  ASSERT_EQ(rgb_aligned.size(), coloured_source->size());
}

// The refinement alone, after any method: a pose 8 degrees and 1 cm off comes back within
// 2 mm and 1 degree, with or without a box (the guess's projection is the box); bad input
// gives a reason.
TEST(PclRegistration, ProjectiveIcpRefinesAGuessOnAnOrganizedCloud)
{
  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = 3;
  so.distractors = 2;
  const auto scene = makeClutteredScene(object, so); // on a table, behind an occluder
  const auto target = depthToCloud(scene->depth, scene->K);
  const auto source = surfaceSamples(object, 4000);
  const auto normals = surfaceNormals(object, 4000);
  Pose guess = scene->object_pose;
  guess.linear() =
      Eigen::AngleAxisd(8 * M_PI / 180, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix() * guess.linear();
  guess.translation() += Eigen::Vector3d(0.006, -0.004, 0.007);

  pcl::ProjectiveIcpRegistration<pcl::PointXYZ> refine;
  refine.setInputSource(source);
  refine.setSourceNormals(normals);
  refine.setInputTarget(target);
  pcl::PointCloud<pcl::PointXYZ> aligned;
  refine.align(aligned, guess.matrix().cast<float>());
  ASSERT_TRUE(refine.hasConverged()) << refine.getFailureReason();
  EXPECT_EQ(aligned.size(), source->size());
  const Eigen::Matrix4f T = refine.getFinalTransformation();
  std::printf("[ proj   ] from 8 deg, 10 mm: %.2f mm, %.2f deg in %d steps, score %.3f\n",
              translationError(T, scene->object_pose) * 1e3, rotationErrorDeg(T, scene->object_pose),
              refine.getResult().iterations, refine.getScore().score);
  EXPECT_LT(translationError(T, scene->object_pose), 0.002);
  EXPECT_LT(rotationErrorDeg(T, scene->object_pose), 1.0);
  EXPECT_GT(refine.getScore().score, 0.5);
  // No k-d tree until getFitnessScore() asks for one (it used to search an empty tree).
  auto* tree = dynamic_cast<hocp::detail::KdTreeOnFirstSearch<pcl::PointXYZ>*>(refine.getSearchMethodTarget().get());
  ASSERT_NE(tree, nullptr);
  EXPECT_FALSE(tree->built());
  const double fitness = refine.getFitnessScore();
  EXPECT_TRUE(tree->built());
  EXPECT_NEAR(fitness, meanSquaredDistance(*source, T, *target), 1e-9);
  refine.setBox(scene->object_box);
  refine.setIntrinsics(scene->K);
  refine.align(aligned, guess.matrix().cast<float>());
  ASSERT_TRUE(refine.hasConverged()) << refine.getFailureReason();
  EXPECT_LT(translationError(refine.getFinalTransformation(), scene->object_pose), 0.002);

  // A source without normals, an unorganized target: a reason each.
  pcl::PointCloud<pcl::Normal>::Ptr bare(new pcl::PointCloud<pcl::Normal>(*normals));
  for (auto& p : *bare)
    p.normal_x = p.normal_y = p.normal_z = 0;
  refine.setSourceNormals(bare);
  refine.align(aligned, guess.matrix().cast<float>());
  EXPECT_FALSE(refine.hasConverged());
  EXPECT_NE(refine.getFailureReason().find("normal"), std::string::npos) << refine.getFailureReason();
  refine.setSourceNormals(nullptr);
  refine.align(aligned, guess.matrix().cast<float>());
  EXPECT_FALSE(refine.hasConverged());
  EXPECT_NE(refine.getFailureReason().find("setSourceNormals"), std::string::npos) << refine.getFailureReason();
  refine.setSourceNormals(normals);
  pcl::PointCloud<pcl::PointXYZ>::Ptr flat(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : *target)
    if (std::isfinite(p.z))
      flat->push_back(p);
  refine.setInputSource(source);
  refine.setInputTarget(flat);
  refine.align(aligned, guess.matrix().cast<float>());
  EXPECT_FALSE(refine.hasConverged());
  EXPECT_NE(refine.getFailureReason().find("organized"), std::string::npos);
}
