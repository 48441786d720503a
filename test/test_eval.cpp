// Evaluation tests: metrics worked out by hand, target boxes, and every baseline family
// recovering a known pose of a rendered object.
#include <hocp/eval/method.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/progress.h>
#include <hocp/eval/refine.h>
#include <hocp/eval/report.h>
#include <hocp/eval/targets.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/synthetic.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <sstream>
#include <thread>

using namespace hocp;
using namespace hocp::eval;
using hocp::test::expectErrorMentioning;
namespace fs = std::filesystem;

namespace {

Pose makePose(const Eigen::Vector3d& axis, double angle, const Eigen::Vector3d& t)
{
  Pose T = Pose::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

std::vector<Eigen::Vector3f> cylinderPoints(float r, float h, int n_around, int n_up)
{
  std::vector<Eigen::Vector3f> pts;
  for (int k = 0; k < n_up; ++k)
    for (int i = 0; i < n_around; ++i) {
      const double a = 2 * M_PI * i / n_around;
      pts.emplace_back(float(r * std::cos(a)), float(r * std::sin(a)), float(-h / 2 + h * k / (n_up - 1)));
    }
  return pts;
}

} // namespace

// ---- metrics ------------------------------------------------------------------------------

TEST(Metrics, AddOfPureTranslationIsItsNorm)
{
  const std::vector<Eigen::Vector3f> pts{{0, 0, 0}, {0.1f, 0, 0}, {0, 0.2f, 0.05f}, {1, 2, 3}};
  const Pose gt = makePose({0.3, 1, 0.2}, 0.9, {0.1, 0.2, 0.8});
  Pose est = gt;
  est.translation() += Eigen::Vector3d(0.003, -0.004, 0.012); // norm 0.013
  EXPECT_NEAR(addError(pts, gt, est), 0.013, 1e-9);
  EXPECT_NEAR(addError(pts, gt, gt), 0.0, 1e-12);
  // ADI <= ADD always.
  EXPECT_LE(adiError(pts, gt, est), addError(pts, gt, est) + 1e-9);
}

TEST(Metrics, AdiOfCylinderRotatedAboutItsAxisIsSmallWhileAddIsLarge)
{
  const float r = 0.05f;
  const ModelPoints model(cylinderPoints(r, 0.1f, 72, 11));
  const Pose gt = makePose({1, 0, 0}, 0.4, {0, 0, 0.7});
  // Rotate the model about its own z axis by 2 sampling steps plus half a step.
  const double angle = 2.5 * 2 * M_PI / 72 + M_PI / 2;
  Pose est = gt * makePose({0, 0, 1}, angle, {0, 0, 0});
  const double add = model.add(gt, est), adi = model.adi(gt, est);
  // ADD: every point moves along a chord 2 r sin(angle / 2).
  EXPECT_NEAR(add, 2 * r * std::sin(angle / 2), 1e-6);
  EXPECT_GT(add, 0.5 * r);
  // ADI: half a sampling step of arc at most.
  EXPECT_LT(adi, 2 * r * std::sin(0.5 * M_PI / 72) + 1e-6);
  EXPECT_DOUBLE_EQ(model.error(gt, est, true), adi);
  EXPECT_DOUBLE_EQ(model.error(gt, est, false), add);
}

TEST(Metrics, CorrectnessAndRecall)
{
  EXPECT_TRUE(isCorrect(0.008, 0.1, 0.08));
  EXPECT_FALSE(isCorrect(0.0081, 0.1, 0.08));
  const std::vector<double> errors{0.005, 0.009, 0.011, std::numeric_limits<double>::infinity()};
  const std::vector<double> diam(4, 0.1);
  EXPECT_DOUBLE_EQ(recall(errors, diam, 0.10), 0.5);
  EXPECT_DOUBLE_EQ(recall(errors, diam, 0.08), 0.25);
  EXPECT_DOUBLE_EQ(recall({}, {}, 0.1), 0.0);
}

TEST(Metrics, PrCurveAndMaxF1ByHand)
{
  // 5 targets; 5 hypotheses, target 4 never hypothesised, target 0 hypothesised twice.
  //  score  target correct   TP acc   P      R     F1
  //  0.9    0      yes       1  1     1      0.2   1/3
  //  0.8    1      no        1  2     1/2    0.2   2/7
  //  0.7    0      yes(dup)  1  3     1/3    0.2   1/4
  //  0.6    2      yes       2  4     1/2    0.4   4/9   <- max
  //  0.5    3      no        2  5     2/5    0.4   2/5
  const std::vector<ScoredHypothesis> h{
      {1, 0.8, false}, {3, 0.5, false}, {0, 0.9, true}, {2, 0.6, true}, {0, 0.7, true}};
  const PrCurve c = prCurve(h, 5);
  ASSERT_EQ(c.points.size(), 5u);
  const double P[] = {1, 0.5, 1.0 / 3, 0.5, 0.4}, R[] = {0.2, 0.2, 0.2, 0.4, 0.4},
               F[] = {1.0 / 3, 2.0 / 7, 0.25, 4.0 / 9, 0.4};
  for (int i = 0; i < 5; ++i) {
    EXPECT_NEAR(c.points[i].precision, P[i], 1e-12) << i;
    EXPECT_NEAR(c.points[i].recall, R[i], 1e-12) << i;
    EXPECT_NEAR(c.points[i].f1, F[i], 1e-12) << i;
  }
  EXPECT_NEAR(c.max_f1, 4.0 / 9, 1e-12);
  EXPECT_DOUBLE_EQ(c.score_at_max_f1, 0.6);
  EXPECT_NEAR(c.precision_at_max_f1, 0.5, 1e-12);
  EXPECT_NEAR(c.recall_at_max_f1, 0.4, 1e-12);
  EXPECT_EQ(prCurve({}, 3).max_f1, 0.0);
}

TEST(Metrics, TiedScoresAreAcceptedTogether)
{
  const PrCurve c = prCurve({{0, 1.0, true}, {1, 1.0, false}}, 2);
  ASSERT_EQ(c.points.size(), 1u);
  EXPECT_DOUBLE_EQ(c.points[0].precision, 0.5);
  EXPECT_DOUBLE_EQ(c.points[0].recall, 0.5);
}

TEST(Metrics, VisibilityBinsAndPercentiles)
{
  EXPECT_EQ(visibilityBin(0.1), "lt0.5");
  EXPECT_EQ(visibilityBin(0.4999), "lt0.5");
  EXPECT_EQ(visibilityBin(0.5), "0.5-0.8");
  EXPECT_EQ(visibilityBin(0.7999), "0.5-0.8");
  EXPECT_EQ(visibilityBin(0.8), "ge0.8");
  EXPECT_EQ(visibilityBin(1.0), "ge0.8");
  EXPECT_DOUBLE_EQ(median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(median({4, 1, 2, 3}), 2.5);
  // numpy.percentile([1..10], 90) = 9.1
  EXPECT_NEAR(percentile({10, 9, 8, 7, 6, 5, 4, 3, 2, 1}, 90), 9.1, 1e-12);
  EXPECT_TRUE(std::isnan(percentile({}, 50)));
}

// ---- targets ------------------------------------------------------------------------------

TEST(Targets, CoarseBoxIsEnlargedAndShiftedWithinBoundsDeterministically)
{
  const Box b{100, 200, 80, 60};
  // No shift: exactly 10% more on each side.
  const Box e = coarseBox(b, 7, 2, 3, 0, 0.10, 0.0);
  EXPECT_EQ(e.x, 92);
  EXPECT_EQ(e.y, 194);
  EXPECT_EQ(e.width, 96);
  EXPECT_EQ(e.height, 72);
  bool any_shift_x = false;
  for (int inst = 0; inst < 200; ++inst) {
    const Box c = coarseBox(b, 7, 2, 3, inst);
    // Centre shifted by at most 5% of the size (+ rounding), size 1.2x (+ rounding).
    const double cx = c.x + c.width / 2.0 - (b.x + b.width / 2.0);
    const double cy = c.y + c.height / 2.0 - (b.y + b.height / 2.0);
    EXPECT_LE(std::abs(cx), 0.05 * b.width + 1.0);
    EXPECT_LE(std::abs(cy), 0.05 * b.height + 1.0);
    EXPECT_GE(c.width, 96);
    EXPECT_LE(c.width, 97);
    EXPECT_GE(c.height, 72);
    EXPECT_LE(c.height, 73);
    any_shift_x |= std::abs(cx) > 1.5;
    // Deterministic.
    const Box d = coarseBox(b, 7, 2, 3, inst);
    EXPECT_EQ(c.x, d.x);
    EXPECT_EQ(c.y, d.y);
  }
  EXPECT_TRUE(any_shift_x);
  // Other seeds and other instances give other shifts.
  int differ = 0;
  for (int inst = 0; inst < 20; ++inst)
    differ += coarseBox(b, 7, 2, 3, inst).x != coarseBox(b, 8, 2, 3, inst).x;
  EXPECT_GT(differ, 5);
}

TEST(Targets, SelectionFiltersVisibilityObjectsFramesAndCaps)
{
  bop::Scene s;
  s.scene_id = 2;
  for (int im : {3, 8, 12}) {
    bop::Frame f;
    f.im_id = im;
    f.K = Intrinsics::linemod();
    for (int obj : {1, 5, 8}) {
      bop::GtInstance g;
      g.obj_id = obj;
      f.gt.push_back(g);
      bop::GtInfo info;
      info.bbox_obj = Box{600, 100, 100, 50};         // partly outside: gets clipped
      info.visib_fract = obj == 5 ? 0.05 : 0.1 * obj; // obj 5 invisible
      f.info.push_back(info);
    }
    s.frames[im] = f;
  }
  TargetOptions o;
  auto all = selectTargets({s}, o);
  EXPECT_EQ(all.size(), 6u); // obj 1 (0.1) and 8 (0.8) in 3 frames
  for (const auto& t : all) {
    EXPECT_NE(t.obj_id, 5);
    EXPECT_LE(t.box.x + t.box.width, 640);
  }
  o.objects = {8};
  o.frames = {3, 12};
  auto sub = selectTargets({s}, o);
  ASSERT_EQ(sub.size(), 2u);
  EXPECT_EQ(sub[0].im_id, 3);
  EXPECT_EQ(sub[1].im_id, 12);
  TargetOptions cap;
  cap.max_targets = 4;
  cap.seed = 3;
  auto a = selectTargets({s}, cap), b = selectTargets({s}, cap);
  ASSERT_EQ(a.size(), 4u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].im_id, b[i].im_id);
    EXPECT_EQ(a[i].instance, b[i].instance);
  }
  // Missing scene_gt_info is an error, not a silent empty set.
  s.frames[3].info.clear();
  EXPECT_THROW(selectTargets({s}, TargetOptions{}), Error);
}

// ---- method interface ---------------------------------------------------------------------

TEST(Methods, RegistryKnowsTheBaselinesAndRejectsUnknownNames)
{
  const auto names = methodNames();
  for (const char* n : {"icp", "pcl-ppf", "pcl-ppf+icp", "cv-ppf", "cv-ppf+icp", "fpfh-sac+icp"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
    EXPECT_EQ(createMethod(n)->name(), n);
  }
  EXPECT_THROW(createMethod("nope"), Error);
}

TEST(Methods, EstimateNeverThrows)
{
  auto m = createMethod("pcl-ppf");
  MethodInput in; // no model, no crop
  const MethodResult r = m->estimate(in);
  EXPECT_FALSE(r.ok);
  EXPECT_FALSE(r.error.empty());
}

namespace {

/** A method whose whole run() is a wait for a lock another thread holds. */
class WaitingMethod : public RegistrationMethod {
public:
  explicit WaitingMethod(std::mutex& shared) : shared_(shared) {}
  std::string name() const override { return "waiting"; }

protected:
  void train(const ObjectModel&) override {}
  MethodResult run(const MethodInput&) override
  {
    const auto lock = lockUntimed(shared_);
    MethodResult r;
    r.ok = true;
    return r;
  }

private:
  std::mutex& shared_;
};

} // namespace

// A concurrent method's time is its own work: the wait for a library object that another
// thread holds (cv-ppf's detector) is left out of estimate()'s seconds.
TEST(Methods, AWaitForASharedObjectIsNotTimed)
{
  std::mutex shared;
  WaitingMethod m(shared);
  ObjectModel model;
  model.obj_id = 7;
  m.prepare(model);
  pcl::PointCloud<pcl::PointXYZ>::Ptr crop(new pcl::PointCloud<pcl::PointXYZ>);
  MethodInput in;
  in.model = &model;
  in.crop = crop;
  std::atomic<bool> holding{false};
  std::thread holder([&] {
    const std::lock_guard<std::mutex> held(shared);
    holding = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(600));
  });
  while (!holding)
    std::this_thread::yield();
  const auto t0 = std::chrono::steady_clock::now();
  const MethodResult r = m.estimate(in);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  holder.join();
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_GE(wall, 0.5) << "estimate() did wait for the lock";
  EXPECT_GE(r.seconds, 0.0);
  EXPECT_LT(r.seconds, wall - 0.4) << "the wait was timed";
  // The next estimate starts from zero: no wait carried over.
  const MethodResult again = m.estimate(in);
  EXPECT_GE(again.seconds, 0.0);
}

// ---- baselines recover a known pose -------------------------------------------------------

namespace {

struct Case {
  std::unique_ptr<ClutteredScene> scene;
  ObjectModel model;
  ModelPoints eval_points;
  Box box;
  pcl::PointCloud<pcl::PointXYZ>::Ptr crop;

  MethodInput input(const Pose* guess = nullptr) const
  {
    MethodInput in;
    in.depth = &scene->depth;
    in.K = scene->K;
    in.box = box;
    in.crop = crop;
    in.model = &model;
    in.initial_guess = guess;
    return in;
  }
  double relError(const MethodResult& r) const
  {
    return r.ok ? eval_points.add(scene->object_pose, r.pose) / model.diameter : 1e9;
  }
};

std::unique_ptr<Case> makeCase(const Mesh& mesh, int obj_id, double diameter, std::uint64_t seed, bool table = true)
{
  auto c = std::make_unique<Case>();
  ClutteredSceneOptions o;
  o.seed = seed;
  o.distractors = 0;
  o.occluder = false;
  o.table = table;
  c->scene = makeClutteredScene(mesh, o);
  c->model = makeObjectModel(obj_id, mesh, diameter, false, 4000, 1);
  c->eval_points = ModelPoints(mesh.vertices);
  c->box = coarseBox(c->scene->object_box, seed, 1, 1, 0).clipped(c->scene->depth.width, c->scene->depth.height);
  c->crop = depthToCloud(c->scene->depth, c->scene->K, c->box);
  return c;
}

const Case& demoCase()
{
  static const std::unique_ptr<Case> c = [] {
    const Mesh m = makeDemoObject();
    return makeCase(m, 1, m.diameter(), 3);
  }();
  return *c;
}

// The same object with nothing else in the crop.
const Case& demoAloneCase()
{
  static const std::unique_ptr<Case> c = [] {
    const Mesh m = makeDemoObject();
    return makeCase(m, 1, m.diameter(), 3, false);
  }();
  return *c;
}

const Case* drillerCase()
{
  static const std::unique_ptr<Case> c = []() -> std::unique_ptr<Case> {
    const std::string path = std::string(HOCP_SHARED_DATA) + "/lmo/models/obj_000008.ply";
    if (!std::filesystem::exists(path))
      return nullptr;
    const Mesh m = loadMesh(path, LengthUnit::Millimetres);
    return makeCase(m, 8, 0.261472, 5);
  }();
  return c.get();
}

MethodResult runMethod(const std::string& name, const Case& c, const Pose* guess = nullptr)
{
  auto m = createMethod(name);
  const double train = m->prepare(c.model);
  const MethodResult r = m->estimate(c.input(guess));
  std::printf("[ %s ] crop %zu pts, train %.2f s, estimate %.2f s, ok %d, ADD/diam %.4f %s\n", name.c_str(),
              c.crop->size(), train, r.seconds, int(r.ok), c.relError(r), r.error.c_str());
  return r;
}

} // namespace

// icp from its default start (crop centroid, identity rotation) is exercised by
// hocp_bench; here it refines a perturbed ground truth (demo object, LM-O driller).
TEST(Baselines, IcpFromSmallPerturbation)
{
  for (const Case* c : {&demoCase(), drillerCase()}) {
    if (!c)
      continue;
    // From a perturbed ground truth: 10 degrees, 2.5 cm.
    const Pose guess = c->scene->object_pose * makePose({1, -2, 1}, 10.0 / 180 * M_PI, {0.02, -0.015, 0.005});
    EXPECT_GT(c->eval_points.add(c->scene->object_pose, guess), 0.1 * c->model.diameter);
    const MethodResult r = runMethod("icp", *c, &guess);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_LT(c->relError(r), 0.1);
    EXPECT_GT(r.score, 0.0);
  }
}

// PCL 1.13's PPFRegistration returns only its top-voted cluster; the table in the crop
// competes for it. At the default (model and scene both at 0.05 d) it recovers the object
// alone in the crop; on the table, this scene's top cluster was the table at that sampling
// (0.70 d, measured with 30-degree clustering) and the object with the model capped at 400
// points, so the table
// case checks the capped setting, and the benchmark measures both (doc/eval.md).
TEST(Baselines, PclPpfPlusIcpFromScratch)
{
  const MethodResult r = runMethod("pcl-ppf+icp", demoAloneCase());
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_LT(demoAloneCase().relError(r), 0.1);
  const MethodResult t = runMethod("pcl-ppf+icp:cap=400", demoCase());
  ASSERT_TRUE(t.ok) << t.error;
  EXPECT_LT(demoCase().relError(t), 0.1);
}

TEST(Baselines, PclPpfGuardsAgainstTinyScenes)
{
  // Fewer scene points than reference samples: PCL would call front() on an empty list.
  const Case& c = demoAloneCase();
  auto tiny = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  for (int i = 0; i < 5; ++i)
    tiny->push_back((*c.crop)[std::size_t(i) * 10]);
  // cv-ppf at OpenCV's own step (0.05) trains for minutes per object: the tests take 0.08.
  for (const char* n : {"pcl-ppf", "cv-ppf:step=0.08", "fpfh-sac+icp", "icp"}) {
    auto m = createMethod(n);
    m->prepare(c.model);
    MethodInput in = c.input();
    in.crop = tiny;
    const MethodResult r = m->estimate(in);
    EXPECT_FALSE(r.ok) << n;
    EXPECT_FALSE(r.error.empty()) << n;
  }
}

TEST(Baselines, CvPpfPlusIcpFromScratch)
{
  const MethodResult r = runMethod("cv-ppf+icp:step=0.08", demoCase());
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_LT(demoCase().relError(r), 0.1);
}

TEST(Baselines, CvPpfPlusPclIcpFromScratch)
{
  const MethodResult r = runMethod("cv-ppf+pcl-icp:step=0.08", demoCase());
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_LT(demoCase().relError(r), 0.1);
}

// At PCL's tutorial settings (the default) FPFH-SAC recovers the object alone in the crop;
// on the table, this scene's consensus goes to a wrong pose at the tutorial's 2.5-leaf
// inlier distance (0.34 d when measured) and to the object at the tighter 1 leaf of earlier
// reports, which the table case checks; the benchmark measures both (doc/eval.md).
TEST(Baselines, FpfhSacPlusIcpFromScratch)
{
  const MethodResult r = runMethod("fpfh-sac+icp", demoAloneCase());
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_LT(demoAloneCase().relError(r), 0.1);
  const MethodResult t = runMethod("fpfh-sac+icp:maxcorr=1:randomness=3", demoCase());
  ASSERT_TRUE(t.ok) << t.error;
  EXPECT_LT(demoCase().relError(t), 0.1);
}

// ---- results files ------------------------------------------------------------------------

TEST(Report, WritesBopCsvSummaryJsonMarkdownAndPng)
{
  const auto dir = std::filesystem::path(testing::TempDir()) / "hocp_test_eval_report";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::vector<TargetRecord> recs;
  for (int i = 0; i < 4; ++i) {
    TargetRecord r;
    r.target.scene_id = 2;
    r.target.im_id = 3 + i;
    r.target.obj_id = 8;
    r.target.visib_fract = 0.3 * i;
    r.diameter = 0.2;
    r.result.ok = i != 3;
    r.result.pose = makePose({0, 0, 1}, 0.5, {0.01, 0.02, 0.8});
    r.result.score = 1.0 - 0.1 * i;
    r.result.seconds = 0.5 + i;
    r.result.hypotheses = {{r.result.pose, r.result.score}};
    r.error = r.result.ok ? 0.01 * i : std::numeric_limits<double>::infinity();
    r.hyp_errors = {r.error};
    recs.push_back(r);
  }
  const MethodSummary s = summarize("icp", recs);
  EXPECT_EQ(s.all.targets, 4);
  EXPECT_DOUBLE_EQ(s.all.recall_010, 0.75);              // errors 0, 0.01, 0.02 <= 0.02; one failure
  EXPECT_DOUBLE_EQ(s.all.recall_008, 0.5);               // 0.016: 0 and 0.01
  EXPECT_NEAR(s.all.f1_008, 2 * 1.0 * 0.5 / 1.5, 1e-12); // first two accepted
  EXPECT_DOUBLE_EQ(s.all.ms_median, 2000);
  EXPECT_EQ(s.by_visibility.at("lt0.5").targets, 2);
  EXPECT_EQ(s.by_visibility.at("0.5-0.8").targets, 1);
  EXPECT_EQ(s.by_visibility.at("ge0.8").targets, 1);
  EXPECT_EQ(s.failures, 1);

  RunInfo info;
  info.dataset = "data";
  info.methods = {"icp"};
  info.targets_total = 4;
  writeResults(dir.string(), info, {{"icp", recs}});
  std::ifstream csv(dir / "icp.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header, "scene_id,im_id,obj_id,score,R,t,time");
  int lines = 0;
  while (std::getline(csv, line))
    ++lines;
  EXPECT_EQ(lines, 3); // the failure has no pose
  std::ifstream js(dir / "summary.json");
  const std::string text((std::istreambuf_iterator<char>(js)), std::istreambuf_iterator<char>());
  for (const char* key :
       {"\"dataset\"", "\"targets\"", "\"methods\"", "\"recall_0.10\"", "\"run\"", "\"recall_0.08\"", "\"f1_0.08\"",
        "\"ms_median\"", "\"ms_p90\"", "\"by_visibility\"", "\"lt0.5\"", "\"0.5-0.8\"", "\"ge0.8\""})
    EXPECT_NE(text.find(key), std::string::npos) << key;
  EXPECT_GT(std::filesystem::file_size(dir / "pr_curves.png"), 1000u);
  EXPECT_GT(std::filesystem::file_size(dir / "summary.md"), 100u);
  std::filesystem::remove_all(dir);
}

// ---- records: full precision, one definition of every figure, shards ---------------------

namespace {

/** Records with the cases the definitions must agree on: failures, equal scores (one a
 *  right pose and one a wrong), an error a hair above 0.10 diameter, every visibility bin,
 *  several hypotheses per target. Times grow with the index, and `slower` scales them. */
std::vector<TargetRecord> craftedRecords(double slower = 1.0, int variant = 0)
{
  std::vector<TargetRecord> recs;
  const double d = 0.2;
  for (int i = 0; i < 12; ++i) {
    TargetRecord r;
    r.index = std::size_t(i);
    r.target.scene_id = 2;
    r.target.im_id = 250 + 10 * i; // tune and check frames
    r.target.obj_id = 1 + i % 3;
    r.target.instance = i % 3;
    r.target.visib_fract = 0.05 + 0.08 * i;
    r.target.gt_pose = makePose({0, 1, 0}, 0.1 * i, {0.01 * i, -0.02, 0.7 + 0.01 * i});
    r.target.bbox_obj = {10 * i, 20, 40, 50};
    r.target.box = {10 * i - 4, 15, 48, 60};
    r.diameter = d;
    r.result.ok = (i + variant) % 5 != 4;
    r.result.pose = makePose({1, 0, 0}, 0.01 * i, {0.01 * i, -0.02, 0.7});
    r.result.score = i == 3 || i == 6 ? 0.5 : 1.0 / (1.0 + ((i + variant) % 12)); // 3 (right) and 6 (wrong) tie
    if (i == 9)
      r.result.score = std::numeric_limits<double>::quiet_NaN(); // ranks as 0, in memory as after a round trip
    r.result.seconds = slower * (0.01 + 0.001 * i);
    if (i % 2 == 0) // a method that says where its time went (on some targets)
      r.result.stages = {{"votes", 0.4 * r.result.seconds}, {"a refinement", 0.5 * r.result.seconds}};
    // Errors: right, wrong, and one just above the 0.10 threshold (0.1000001 d).
    const double e = i == 7 ? 0.1000001 * d : ((i + variant) % 2 ? 0.05 * d : 0.12 * d) * (i == 6 ? 2 : 1);
    r.error = r.result.ok ? e : std::numeric_limits<double>::infinity();
    if (r.result.ok)
      for (int h = 0; h < 3; ++h) {
        r.result.hypotheses.push_back({r.result.pose, (i == 9 ? 0.3 : r.result.score) - 0.01 * h});
        r.hyp_errors.push_back(h == 0 ? r.error : 0.01 * d * h);
      }
    recs.push_back(r);
  }
  return recs;
}

RunInfo craftedInfo(int top_k = 1)
{
  RunInfo info;
  info.dataset = "crafted";
  info.selection = "crafted records";
  info.methods = {"a", "b"};
  info.targets_total = 12;
  info.pr_top_k = top_k;
  info.time_reference = "a";
  return info;
}

fs::path freshDir(const std::string& name)
{
  const fs::path dir = fs::path(testing::TempDir()) / ("hocp_test_eval_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string slurp(const fs::path& p)
{
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

} // namespace

TEST(Records, RoundTripAtFullPrecision)
{
  const fs::path dir = freshDir("roundtrip");
  const auto recs = craftedRecords();
  writeResults(dir.string(), craftedInfo(), {{"a", recs}, {"b", craftedRecords(3.0, 1)}});
  const auto back = readRecords((dir / "records.jsonl").string());
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].name, "a");
  ASSERT_EQ(back[0].records.size(), recs.size());
  for (std::size_t i = 0; i < recs.size(); ++i) {
    const TargetRecord &x = recs[i], &y = back[0].records[i];
    EXPECT_EQ(x.index, y.index);
    EXPECT_EQ(x.target.im_id, y.target.im_id);
    EXPECT_EQ(x.target.visib_fract, y.target.visib_fract); // bit for bit
    EXPECT_TRUE(x.target.gt_pose.matrix() == y.target.gt_pose.matrix());
    EXPECT_TRUE(x.result.pose.matrix() == y.result.pose.matrix());
    EXPECT_EQ(x.result.ok, y.result.ok);
    if (std::isfinite(x.result.score))
      EXPECT_EQ(x.result.score, y.result.score);
    else
      EXPECT_TRUE(std::isnan(y.result.score)); // written as null, ranked as 0
    EXPECT_EQ(x.result.seconds, y.result.seconds);
    ASSERT_EQ(x.result.stages.size(), y.result.stages.size()); // in order, bit for bit
    for (std::size_t k = 0; k < x.result.stages.size(); ++k) {
      EXPECT_EQ(x.result.stages[k].name, y.result.stages[k].name);
      EXPECT_EQ(x.result.stages[k].seconds, y.result.stages[k].seconds);
    }
    EXPECT_EQ(x.error, y.error); // +inf for the failures
    EXPECT_EQ(x.hyp_errors, y.hyp_errors);
    EXPECT_EQ(x.target.box.x, y.target.box.x);
  }
  // The hair above 0.10 diameter is wrong in the summary (a 3-decimal log would call it 0.100).
  const MethodSummary s = summarize("a", back[0].records);
  int right = 0;
  for (const auto& r : recs)
    right += r.result.ok && isCorrect(r.error, r.diameter, 0.10);
  EXPECT_DOUBLE_EQ(s.all.recall_010, right / 12.0);
  EXPECT_FALSE(isCorrect(recs[7].error, recs[7].diameter, 0.10));
  // b takes three times as long as a on every target.
  const std::string summary = slurp(dir / "summary.json");
  EXPECT_NE(summary.find("\"time_ratio_median\": 3.0"), std::string::npos) << summary;
  fs::remove_all(dir);
}

TEST(Records, ThePythonReportComputesTheSameFiguresAsTheSummary)
{
  for (int top_k : {1, 3}) {
    const fs::path dir = freshDir("python" + std::to_string(top_k));
    writeResults(dir.string(), craftedInfo(top_k), {{"a", craftedRecords()}, {"b", craftedRecords(3.0, 1)}});
    const std::string cmd = "python3 '" + std::string(HOCP_SCRIPTS_DIR) + "/bench_records.py' verify '" + dir.string() +
                            "' > '" + (dir / "verify.txt").string() + "' 2>&1";
    const int rc = std::system(cmd.c_str());
    EXPECT_EQ(rc, 0) << "top-k " << top_k << ": " << slurp(dir / "verify.txt");
    // And the check catches a figure that does not follow from the records.
    std::string summary = slurp(dir / "summary.json");
    const std::size_t at = summary.find("\"recall_0.10\": ");
    ASSERT_NE(at, std::string::npos);
    summary.replace(at, 15, "\"recall_0.10\": 0.999, \"x\": ");
    {
      std::ofstream f(dir / "summary.json", std::ios::binary);
      f << summary;
    }
    EXPECT_NE(std::system(cmd.c_str()), 0) << "a wrong recall in summary.json was not noticed";
    EXPECT_NE(slurp(dir / "verify.txt").find("recall_0.10"), std::string::npos);
    fs::remove_all(dir);
  }
}

TEST(Records, MergedShardsEqualOneRun)
{
  const fs::path whole = freshDir("whole"), s0 = freshDir("shard0"), s1 = freshDir("shard1"), s2 = freshDir("shard2"),
                 merged = freshDir("merged");
  const auto a = craftedRecords(), b = craftedRecords(3.0, 1);
  writeResults(whole.string(), craftedInfo(), {{"a", a}, {"b", b}});
  // Three shards: index % 3.
  const fs::path shard_dirs[] = {s0, s1, s2};
  for (int k = 0; k < 3; ++k) {
    RunInfo info = craftedInfo();
    info.shard_index = k;
    info.shard_count = 3;
    info.prepare_seconds["a"][1] = 10.0 * (k + 1); // every shard prepared object 1
    if (k == 2)
      info.prepare_seconds["a"][3] = 7.0; // one shard alone prepared object 3
    std::vector<TargetRecord> sa, sb;
    for (std::size_t i = 0; i < a.size(); ++i)
      if (int(i % 3) == k) {
        sa.push_back(a[i]);
        sb.push_back(b[i]);
      }
    writeResults(shard_dirs[k].string(), info, {{"a", sa}, {"b", sb}});
  }
  auto [info, runs] = mergeShards({s2.string(), s0.string(), s1.string()}); // any order
  // Preparation: the mean over the shards that prepared the object.
  EXPECT_DOUBLE_EQ(info.prepare_seconds.at("a").at(1), 20.0);
  EXPECT_DOUBLE_EQ(info.prepare_seconds.at("a").at(3), 7.0);
  info.prepare_seconds.clear(); // (the one run above prepared nothing)
  writeResults(merged.string(), info, runs);
  EXPECT_EQ(slurp(merged / "records.jsonl"), slurp(whole / "records.jsonl"));
  EXPECT_EQ(slurp(merged / "a.csv"), slurp(whole / "a.csv"));
  const std::string sm = slurp(merged / "summary.json"), sw = slurp(whole / "summary.json");
  // Equal up to the "run" block (which names the shards).
  EXPECT_EQ(sm.substr(0, sm.find("\"run\"")), sw.substr(0, sw.find("\"run\"")));

  // A shard that ran an extra method joins on the methods asked for, and gives the same
  // records for them; a method a shard did not run, or a dropped time reference, is refused.
  {
    RunInfo extra = craftedInfo();
    extra.shard_index = 1;
    extra.shard_count = 3;
    extra.methods.push_back("c");
    std::vector<TargetRecord> sa, sb;
    for (std::size_t i = 1; i < a.size(); i += 3) {
      sa.push_back(a[i]);
      sb.push_back(b[i]);
    }
    const fs::path s1x = freshDir("shard1x"), merged_ab = freshDir("merged_ab");
    writeResults(s1x.string(), extra, {{"a", sa}, {"b", sb}, {"c", sa}});
    expectErrorMentioning([&] { mergeShards({s0.string(), s1x.string(), s2.string()}); }, {"methods differ"});
    auto [kept_info, kept] = mergeShards({s0.string(), s1x.string(), s2.string()}, {"a", "b"});
    ASSERT_EQ(kept.size(), 2u);
    EXPECT_EQ(kept_info.methods, (std::vector<std::string>{"a", "b"}));
    kept_info.prepare_seconds.clear();
    writeResults(merged_ab.string(), kept_info, kept);
    EXPECT_EQ(slurp(merged_ab / "records.jsonl"), slurp(whole / "records.jsonl"));
    expectErrorMentioning(
        [&] {
          mergeShards({s0.string(), s1x.string(), s2.string()}, {"a", "c"});
        },
        {"did not run method 'c'"});
    expectErrorMentioning(
        [&] {
          mergeShards({s0.string(), s1.string(), s2.string()}, {"b"});
        }, // a is it
        {"time reference 'a'"});
    fs::remove_all(s1x);
    fs::remove_all(merged_ab);
  }

  // Not shards of one run: refused, naming what is wrong.
  expectErrorMentioning([&] { mergeShards({s0.string(), s1.string()}); }, {"2 of 3 shards"});
  expectErrorMentioning([&] { mergeShards({s0.string(), s0.string(), s1.string()}); }, {"given twice"});
  RunInfo other = craftedInfo();
  other.selection = "other frames";
  other.shard_index = 2;
  other.shard_count = 3;
  writeResults(s2.string(), other, {{"a", {a[2]}}, {"b", {b[2]}}});
  expectErrorMentioning([&] { mergeShards({s0.string(), s1.string(), s2.string()}); }, {"target selections differ"});
  // A shard holding a target of another shard.
  RunInfo third = craftedInfo();
  third.shard_index = 2;
  third.shard_count = 3;
  writeResults(s2.string(), third, {{"a", {a[1]}}, {"b", {b[1]}}});
  expectErrorMentioning([&] { mergeShards({s0.string(), s1.string(), s2.string()}); }, {"not in shard 2/3"});
  // A damaged records file names its line.
  {
    std::ofstream f(s1 / "records.jsonl", std::ios::app);
    f << "{\"method\": \"a\"}\n";
  }
  expectErrorMentioning([&] { readRecords((s1 / "records.jsonl").string()); }, {"line 9"});
  for (const auto& d : {whole, s0, s1, s2, merged})
    fs::remove_all(d);
}

// The progress log of a run gives back every finished target's records bit for bit; a
// last line cut short by a kill is dropped (that target runs again), a damaged line
// elsewhere is named, and the log of another run is refused, naming what differs.
TEST(Progress, FinishedTargetsComeBackWhole)
{
  const fs::path dir = freshDir("progress");
  const fs::path log = dir / "progress.jsonl";
  const auto a = craftedRecords(), b = craftedRecords(3.0, 1);
  const RunInfo info = craftedInfo();
  std::vector<ProgressEntry> written;
  {
    std::ofstream f(log);
    f << progressHeader(info) << "\n";
    for (std::size_t place : {4u, 0u, 7u}) { // finished out of order (parallel jobs)
      ProgressEntry e;
      e.place = place;
      e.load = 1.25;
      e.elapsed = 10.0 + double(place);
      e.session = 1;
      e.build = "build 1";
      e.records = {{"a", a[place]}, {"b", b[place]}};
      f << progressLine(e) << "\n";
      written.push_back(e);
    }
  }
  const std::string whole = slurp(log);
  auto back = readProgress(log.string(), info).entries;
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].place, written[i].place);
    EXPECT_EQ(back[i].elapsed, written[i].elapsed);
    EXPECT_EQ(back[i].build, "build 1");
    ASSERT_EQ(back[i].records.size(), 2u);
    for (std::size_t m = 0; m < 2; ++m) {
      EXPECT_EQ(back[i].records[m].first, written[i].records[m].first);
      EXPECT_EQ(recordJson("x", back[i].records[m].second), recordJson("x", written[i].records[m].second));
    }
  }
  EXPECT_EQ(back[1].records[0].second.error, a[0].error);
  // The jobs, the load and the times are not part of a run's identity.
  RunInfo more_jobs = info;
  more_jobs.jobs = 8;
  more_jobs.load_start = 3.0;
  EXPECT_EQ(readProgress(log.string(), more_jobs).entries.size(), 3u);

  // A second session's line; then killed while writing the next entry: the three entries
  // stand, the sessions are counted, and the whole lines end where the cut one begins.
  {
    std::ofstream f(log, std::ios::app);
    f << progressSessionLine({2, "build 2", 4}) << "\n";
    f << whole.substr(whole.find('\n') + 1, 200); // the first entry's first 200 characters
  }
  const Progress cut = readProgress(log.string(), info);
  EXPECT_EQ(cut.entries.size(), 3u);
  ASSERT_EQ(cut.sessions.size(), 1u);
  EXPECT_EQ(cut.sessions[0].session, 2);
  EXPECT_EQ(cut.sessions[0].build, "build 2");
  EXPECT_EQ(cut.whole_bytes, fs::file_size(log) - 200);
  // A damaged line before the last one is an error naming it.
  {
    std::ofstream f(log, std::ios::app);
    f << "\n" << whole.substr(whole.find('\n') + 1);
  }
  expectErrorMentioning([&] { readProgress(log.string(), info); }, {"line 6", "not a progress line"});

  // Another run's log: other methods, another shard, other targets.
  RunInfo other = info;
  other.methods = {"a", "c"};
  expectErrorMentioning([&] { readProgress(log.string(), other); },
                        {"another run", "methods", "\"c\"", "--overwrite without --resume"});
  other = info;
  other.shard_count = 2;
  expectErrorMentioning([&] { readProgress(log.string(), other); }, {"another run", "shard"});
  other = info;
  other.targets_hash = "0123456789abcdef";
  expectErrorMentioning([&] { readProgress(log.string(), other); }, {"targets_hash"});
  fs::remove_all(dir);
}

TEST(Methods, SettingsFollowTheName)
{
  EXPECT_NO_THROW(createMethod("pcl-ppf+icp:rot=20:cap=400"));
  EXPECT_NO_THROW(createMethod("cv-ppf+icp:step=0.08:icp_scene=crop"));
  EXPECT_NO_THROW(createMethod("fpfh-sac+icp:maxcorr=1:randomness=3"));
  expectErrorMentioning([] { createMethod("pcl-ppf:rotation=20"); }, {"no option 'rotation'"});
  expectErrorMentioning([] { createMethod("pcl-ppf:rot=fast"); }, {"'rot'"});
  expectErrorMentioning([] { createMethod("pcl-ppf:rot=0"); }, {"rot must be"});
  expectErrorMentioning([] { createMethod("pcl-ppf:rot"); }, {"key=value"});
  expectErrorMentioning([] { createMethod("pcl-ppf:rot=12:rot=20"); }, {"given twice"});
  expectErrorMentioning([] { createMethod("cv-ppf:icp_scene=crop"); }, {"cv-ppf+icp only"});
  expectErrorMentioning([] { createMethod("icp:x=1"); }, {"no option 'x'"});
}

TEST(Targets, TuneAndCheckFramesAndTheDepthRange)
{
  bop::Scene s;
  s.scene_id = 2;
  for (int im : {3, 299, 300, 611}) {
    bop::Frame f;
    f.im_id = im;
    f.K = Intrinsics::linemod();
    bop::GtInstance g;
    g.obj_id = 1;
    g.pose = makePose({0, 0, 1}, 0, {0, 0, 0.5 + im / 1000.0});
    f.gt = {g};
    bop::GtInfo gi;
    gi.visib_fract = 0.9;
    gi.bbox_obj = {100, 100, 50, 50};
    f.info = {gi};
    s.frames[im] = f;
  }
  auto ids = [&](const TargetOptions& o) {
    std::vector<int> out;
    for (const auto& t : selectTargets({s}, o))
      out.push_back(t.im_id);
    return out;
  };
  TargetOptions o;
  EXPECT_EQ(ids(o), (std::vector<int>{3, 299, 300, 611}));
  o.half = FrameHalf::Tune;
  EXPECT_EQ(ids(o), (std::vector<int>{3, 299}));
  o.half = FrameHalf::Check;
  EXPECT_EQ(ids(o), (std::vector<int>{300, 611}));
  o.half = FrameHalf::All;
  o.min_depth = 0.79; // depths 0.503, 0.799, 0.8, 1.111
  o.max_depth = 0.81;
  EXPECT_EQ(ids(o), (std::vector<int>{299, 300}));
}

// The +refine methods' score is told the box's margin by the input (hocp_bench: as its boxes
// are made) unless the name sets one; a margin out of range is refused by name.
TEST(RefineSettings, TheBoxMarginComesFromTheInputUnlessTheNameSetsIt)
{
  std::string name;
  MethodOptions none = MethodOptions::parse("ihf+refine", &name);
  const PoolOptions left = poolOptionsFrom(none);
  MethodInput told, blind;
  told.box_margin = 0.1;
  EXPECT_EQ(poolOptionsFor(left, told).score.box_margin, 0.1);
  EXPECT_LT(poolOptionsFor(left, blind).score.box_margin, 0) << "an input that says nothing: off";
  MethodOptions off = MethodOptions::parse("ihf+refine:box_margin=-1:box_weight=1", &name);
  const PoolOptions pinned = poolOptionsFrom(off);
  EXPECT_EQ(poolOptionsFor(pinned, told).score.box_margin, -1);
  EXPECT_EQ(pinned.score.box_weight, 1);
  for (const char* bad : {"ihf+refine:box_margin=11", "ihf+refine:box_margin=-2", "ihf+refine:box_weight=-1"}) {
    MethodOptions o = MethodOptions::parse(bad, &name);
    try {
      poolOptionsFrom(o);
      ADD_FAILURE() << bad << " was taken";
    }
    catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(std::string(bad).substr(11, 10)), std::string::npos) << e.what();
    }
  }
}
