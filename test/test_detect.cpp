// Detection without a box (issue 19): proposals, the detector on generated scenes with
// zero, one and two instances and two objects, a wrong object's forest, and the score
// calibration.
#include "test_util.h"

#include <hocp/detection/detector.h>
#include <hocp/detection/evaluation.h>
#include <hocp/detection/hough_forest_detection.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/eval/detect_method.h>
#include <hocp/eval/metrics.h>
#include <hocp/registration/ihf_training.h>
#include <hocp/render/sensor_model.h>
#include <hocp/render/synthetic.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <fstream>
#include <random>
#include <sstream>

namespace {
using namespace hocp;

/** A second object, unlike the demo bracket: a 12 x 5 x 4 cm bar with a post at one end. */
Mesh makePostObject()
{
  Mesh m = makeBox({0.12f, 0.05f, 0.04f});
  Mesh post = makeCylinder(0.022f, 0.07f, 32);
  post.transform(Eigen::Affine3f(Eigen::Translation3f(0.04f, 0.0f, 0.055f)));
  m.append(post);
  const Eigen::Vector3f c = m.bounds().center();
  m.transform(Eigen::Affine3f(Eigen::Translation3f(-c)));
  m.name = "post";
  return m;
}

/** An object standing on the table at (x, y) (metres, world frame) turned by yaw. */
struct Placement {
  int object = 0; ///< 0: the demo bracket, 1: the post object, 2: a distractor box
  double x = 0, y = 0, yaw_deg = 0;
};

/** A table (z = 0) seen from 0.8 m at 45 degrees elevation, objects standing on it,
 *  rendered and passed through the Kinect v1 model. */
struct TableScene {
  Intrinsics K = Intrinsics::linemod();
  std::vector<Mesh> meshes;
  std::vector<Pose> poses; ///< model to camera, per placement
  std::vector<int> objects;
  DepthImage depth;
};

TableScene makeTableScene(const std::vector<Mesh>& objects, const std::vector<Placement>& placements,
                          std::uint64_t noise_seed = 1)
{
  TableScene s;
  const double el = 45 * M_PI / 180, az = 0.6;
  const Eigen::Vector3d dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  const Pose camera_from_world = lookAtPose(dir, 0.8, 0.0, Eigen::Vector3d(0, 0, 0.04));
  s.meshes.reserve(placements.size() + 1);
  s.meshes.push_back(makePlane(3.0f, 3.0f));
  std::vector<RenderItem> items{{&s.meshes[0], camera_from_world, 1}};
  for (const auto& p : placements) {
    s.meshes.push_back(p.object < 2 ? objects[std::size_t(p.object)] : makeBox({0.05f, 0.05f, 0.09f}));
    const Mesh& m = s.meshes.back();
    Pose world = Pose::Identity();
    world.linear() = Eigen::AngleAxisd(p.yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    world.translation() = Eigen::Vector3d(p.x, p.y, -m.bounds().min().z());
    s.poses.push_back(camera_from_world * world);
    s.objects.push_back(p.object);
    items.push_back({&m, s.poses.back(), std::uint16_t(items.size() + 1)});
  }
  DepthImage clean;
  DepthRenderer(s.K).render(items, clean);
  KinectV1Options sensor;
  sensor.seed = noise_seed;
  s.depth = applyKinectV1(clean, s.K, sensor);
  return s;
}

/** Two forests trained once for every test: the demo bracket and the post object. */
class DetectTest : public ::testing::Test {
protected:
  static void SetUpTestSuite()
  {
    objects_ = new std::vector<Mesh>{makeDemoObject(), makePostObject()};
    forests_ = new std::vector<std::shared_ptr<const IhfModel>>;
    for (const Mesh& m : *objects_)
      forests_->push_back(trainIhf(m, IhfTrainingOptions::quick(0.8)));
  }
  static void TearDownTestSuite()
  {
    delete objects_;
    delete forests_;
  }
  /** The generated scenes' threshold: their right poses score above it and the wrong ones
   *  below (measured at k = 2: 0.66-0.88 against at most 0.64). It is under LM-O's default
   *  (0.8, chosen on its tune frames), whose scenes and objects differ. */
  static DetectorOptions sceneOptions()
  {
    DetectorOptions o;
    o.min_confidence = 0.65;
    return o;
  }
  static Detector detectorFor(std::initializer_list<int> which, const DetectorOptions& o = sceneOptions())
  {
    Detector d(o);
    for (const int k : which)
      d.addObject(k + 1, (*forests_)[std::size_t(k)]);
    return d;
  }
  /** ADD of `pose` against the placement's true pose, in diameters. */
  static double addError(const TableScene& s, std::size_t placement, const Pose& pose)
  {
    const Mesh& m = (*objects_)[std::size_t(s.objects[placement])];
    return eval::addError(m.vertices, s.poses[placement], pose) / m.diameter();
  }
  /** For every placement of an object: the ADD (diameters) of the instance nearest to it of
   *  that object, or infinity when none is. */
  static std::vector<double> matchErrors(const TableScene& s, const DetectionResult& r)
  {
    std::vector<double> out;
    for (std::size_t p = 0; p < s.poses.size(); ++p) {
      if (s.objects[p] > 1)
        continue;
      double best = std::numeric_limits<double>::infinity();
      for (const auto& d : r.instances)
        if (d.object == s.objects[p] || (d.obj_id - 1 == s.objects[p]))
          best = std::min(best, addError(s, p, d.pose));
      out.push_back(best);
    }
    return out;
  }
  /** The instances, for a failure message. */
  static std::string describe(const TableScene& s, const DetectionResult& r)
  {
    std::ostringstream out;
    for (const auto& d : r.instances) {
      double add = std::numeric_limits<double>::infinity();
      for (std::size_t p = 0; p < s.poses.size(); ++p)
        if (s.objects[p] == d.object)
          add = std::min(add, addError(s, p, d.pose));
      out << d.name << " confidence " << d.confidence << " round " << d.round << " explains " << d.explained_pixels
          << " px in " << d.explained_box.x << "," << d.explained_box.y << " " << d.explained_box.width << "x"
          << d.explained_box.height << ", ADD " << add << " d, overlaps";
      for (const auto& e : r.instances) {
        int both = 0;
        for (std::size_t i = 0; i < e.explained.data.size(); ++i)
          both += e.explained.data[i] && d.explained.data[i];
        out << " " << both;
      }
      out << "; ";
    }
    return out.str();
  }
  static std::vector<Mesh>* objects_;
  static std::vector<std::shared_ptr<const IhfModel>>* forests_;
};
std::vector<Mesh>* DetectTest::objects_ = nullptr;
std::vector<std::shared_ptr<const IhfModel>>* DetectTest::forests_ = nullptr;

TEST_F(DetectTest, ProposalsRemoveTheTableAndSeparateStandingObjects)
{
  const TableScene s = makeTableScene(*objects_, {{0, -0.12, 0.0, 30}, {1, 0.12, 0.02, 80}});
  const Regions r = segmentRegions(s.depth, s.K);
  EXPECT_GE(r.planes, 1);
  // Most of each object's visible vertices fall in one region of its own; no region holds both.
  std::vector<int> labels;
  for (std::size_t k = 0; k < s.poses.size(); ++k) {
    std::map<int, int> votes;
    for (const Eigen::Vector3f& v : s.meshes[k + 1].vertices) {
      const Eigen::Vector2d uv = s.K.project(s.poses[k] * v.cast<double>());
      if (s.K.width > uv.x() && uv.x() >= 0 && s.K.height > uv.y() && uv.y() >= 0 &&
          r.labels(int(uv.x()), int(uv.y())) > 0)
        ++votes[r.labels(int(uv.x()), int(uv.y()))];
    }
    int best = 0, most = 0;
    for (const auto& [label, n] : votes)
      if (n > most)
        best = label, most = n;
    labels.push_back(best);
  }
  ASSERT_EQ(labels.size(), 2u);
  EXPECT_GT(labels[0], 0);
  EXPECT_GT(labels[1], 0);
  EXPECT_NE(labels[0], labels[1]);
  // The table is gone: a pixel on it far from both objects is a plane pixel.
  EXPECT_EQ(r.labels(20, s.K.height - 20), Regions::kPlane);
  const std::vector<Proposal> props = proposeBoxes(r, s.K, {objects_->at(0).diameter()});
  for (int label : labels) {
    const bool has = std::any_of(props.begin(), props.end(), [&](const Proposal& p) { return p.region == label; });
    EXPECT_TRUE(has) << "region " << label;
  }
}

TEST_F(DetectTest, ProposalsOfBadInputAreEmpty)
{
  const Intrinsics K = Intrinsics::linemod();
  EXPECT_TRUE(segmentRegions(DepthImage(), K).boxes.empty());
  EXPECT_TRUE(segmentRegions(DepthImage(K.width, K.height, 0.0f), K).boxes.empty());
  EXPECT_TRUE(segmentRegions(DepthImage(320, 240, 1.0f), K).boxes.empty()); // another size than K
  EXPECT_TRUE(Detector().detect(DepthImage(K.width, K.height, 0.0f), K).instances.empty());
}

TEST_F(DetectTest, AnEmptyTableHasNoInstance)
{
  const TableScene s = makeTableScene(*objects_, {{2, 0.0, 0.0, 20}, {2, 0.15, 0.05, 60}});
  const DetectionResult r = detectorFor({0, 1}).detect(s.depth, s.K);
  EXPECT_TRUE(r.instances.empty()) << r.instances.size() << " instances, the first " << r.instances[0].name
                                   << " confidence " << r.instances[0].confidence;
}

TEST_F(DetectTest, OneInstanceIsFoundAtItsPose)
{
  const TableScene s = makeTableScene(*objects_, {{0, 0.0, 0.0, 40}, {2, 0.18, 0.06, 10}});
  const DetectionResult r = detectorFor({0}).detect(s.depth, s.K);
  ASSERT_EQ(r.instances.size(), 1u);
  EXPECT_LT(addError(s, 0, r.instances[0].pose), 0.1);
  EXPECT_GE(r.instances[0].confidence, sceneOptions().min_confidence);
  EXPECT_GT(r.instances[0].explained_pixels, 500);
  EXPECT_GT(r.registrations, 0);
}

TEST_F(DetectTest, TwoInstancesOfOneObjectAreBothFound)
{
  const TableScene s = makeTableScene(*objects_, {{0, -0.13, 0.0, 40}, {0, 0.13, 0.03, 150}});
  const DetectionResult r = detectorFor({0}).detect(s.depth, s.K);
  EXPECT_EQ(r.instances.size(), 2u);
  for (const double e : matchErrors(s, r))
    EXPECT_LT(e, 0.1);
}

// hocp_bench's localization task: "detect" is the detector over the target's object alone,
// given the whole image; it needs no box, while the forest's registration does.
TEST_F(DetectTest, TheDetectMethodFindsEachObjectInTheWholeImage)
{
  const TableScene s = makeTableScene(*objects_, {{0, -0.12, 0.0, 30}, {1, 0.12, 0.02, 80}});
  auto forests = std::make_shared<eval::ForestSource>();
  forests->add(1, (*forests_)[0]);
  forests->add(2, (*forests_)[1]);
  eval::registerDetectMethod(forests);
  eval::registerIhfMethods(forests);
  auto detect = eval::createMethod("detect");
  EXPECT_TRUE(detect->findsWithoutBox());
  EXPECT_TRUE(eval::createMethod("pcl-ppf+icp")->findsWithoutBox());
  EXPECT_FALSE(eval::createMethod("ihf+refine")->findsWithoutBox());
  EXPECT_THROW(eval::createMethod("detect:nope=1"), Error);
  eval::MethodInput in;
  in.depth = &s.depth;
  in.K = s.K;
  in.box = Box{0, 0, s.K.width, s.K.height};
  in.crop = depthToCloud(s.depth, s.K, in.box);
  for (int k : {0, 1}) {
    const Mesh& mesh = (*objects_)[std::size_t(k)];
    const eval::ObjectModel model = eval::makeObjectModel(k + 1, mesh, mesh.diameter());
    detect->prepare(model);
    in.model = &model;
    const eval::MethodResult r = detect->estimate(in);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_LT(addError(s, std::size_t(k), r.pose), 0.1) << mesh.name;
    // The best instance of the detector over that object alone, keeping every instance.
    DetectorOptions all;
    all.min_confidence = -1;
    const DetectionResult alone = detectorFor({k}, all).detect(s.depth, s.K);
    ASSERT_FALSE(alone.instances.empty());
    EXPECT_TRUE(r.pose.isApprox(alone.instances.front().pose, 1e-12));
    EXPECT_DOUBLE_EQ(r.score, alone.instances.front().confidence);
    ASSERT_FALSE(r.stages.empty());
    EXPECT_EQ(r.stages.front().name, "proposals");
  }
}

TEST_F(DetectTest, TouchingInstancesAreFoundInWindowsOfTheirSize)
{
  // The two brackets touch: one region, which windows of the bracket's size split.
  const TableScene s = makeTableScene(*objects_, {{0, -0.05, 0.0, 0}, {0, 0.07, 0.0, 0}});
  const DetectionResult r = detectorFor({0, 1}).detect(s.depth, s.K);
  EXPECT_TRUE(std::any_of(r.proposals.begin(), r.proposals.end(), [](const Proposal& p) { return p.window_for == 0; }));
  EXPECT_EQ(r.instances.size(), 2u) << describe(s, r);
  for (const double e : matchErrors(s, r))
    EXPECT_LT(e, 0.1);
}

TEST(Proposals, ARegionLargerThanAnObjectGetsWindowsOfItsSize)
{
  // One 300 x 100 pixel region at 1 m; an object of 0.1 m is 100 pixels across there
  // (fx = 1000): its own box, and windows every 50 pixels along it for that object only.
  Intrinsics K;
  K.fx = K.fy = 1000;
  K.cx = 320;
  K.cy = 240;
  K.width = 640;
  K.height = 480;
  Regions r;
  r.labels = Image<int>(K.width, K.height, 0);
  for (int y = 200; y < 300; ++y)
    for (int x = 100; x < 400; ++x)
      r.labels(x, y) = 1;
  r.boxes = {{100, 200, 300, 100}};
  r.pixels = {300 * 100};
  r.depths = {1.0};
  ProposalOptions o;
  o.box_margin = 0;
  const std::vector<Proposal> props = proposeBoxes(r, K, {0.1, 0.5}, o);
  ASSERT_FALSE(props.empty());
  EXPECT_EQ(props[0].window_for, -1);
  EXPECT_EQ(props[0].box.x, 100);
  EXPECT_EQ(props[0].box.width, 300);
  std::vector<int> centres;
  for (const Proposal& p : props) {
    EXPECT_NE(p.window_for, 1); // the 0.5 m object is larger than the region: no windows
    if (p.window_for == 0) {
      EXPECT_EQ(p.box.width, 100);
      EXPECT_EQ(p.box.height, 100);
      centres.push_back(p.box.x + 50);
    }
  }
  EXPECT_EQ(centres, (std::vector<int>{150, 200, 250, 300, 350}));
}

TEST_F(DetectTest, TwoObjectsAreEachFoundByTheirForest)
{
  const TableScene s = makeTableScene(*objects_, {{0, -0.12, 0.0, 200}, {1, 0.12, 0.02, 70}});
  const DetectionResult r = detectorFor({0, 1}).detect(s.depth, s.K);
  EXPECT_EQ(r.instances.size(), 2u);
  for (const double e : matchErrors(s, r))
    EXPECT_LT(e, 0.1);
}

TEST_F(DetectTest, AWrongObjectsForestFindsNothing)
{
  const TableScene s = makeTableScene(*objects_, {{0, 0.0, 0.0, 40}});
  const DetectionResult r = detectorFor({1}).detect(s.depth, s.K);
  EXPECT_TRUE(r.instances.empty()) << "a post object found with confidence " << r.instances[0].confidence;
  EXPECT_FALSE(r.candidates.empty()); // it was tried, and rejected
}

TEST_F(DetectTest, RefusesAForestItCannotUse)
{
  Detector d;
  test::expectErrorMentioning([&] { d.addObject(3, nullptr); }, {"object 3", "null"});
  test::expectErrorMentioning(
      [] {
        DetectorOptions o;
        o.suppression_overlap = 2;
        Detector bad(o);
      },
      {"suppression_overlap"});
  test::expectErrorMentioning( // it refines its own pool: nothing would resume held-back iterations
      [] {
        DetectorOptions o;
        o.ihf.iterate_below = 0.6;
        Detector bad(o);
      },
      {"iterate_below"});
}

// ---- calibration ---------------------------------------------------------------------

TEST(ScoreCalibration, RecoversAKnownLogistic)
{
  // Scores uniform in [0, 1], correct with probability 1 / (1 + exp(-(12 s - 6))).
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uni(0, 1);
  std::vector<double> scores;
  std::vector<bool> correct;
  for (int i = 0; i < 20000; ++i) {
    const double s = uni(rng);
    scores.push_back(s);
    correct.push_back(uni(rng) < 1 / (1 + std::exp(-(12 * s - 6))));
  }
  const ScoreCalibration c = fitScoreCalibration(scores, correct);
  EXPECT_NEAR(c.slope, 12, 0.6);
  EXPECT_NEAR(c.offset, -6, 0.3);
  EXPECT_NEAR(c.probability(0.5), 0.5, 0.02);
  // On held-out samples the predicted and observed accuracy agree in every bin.
  std::vector<double> p;
  std::vector<bool> held;
  for (int i = 0; i < 20000; ++i) {
    const double s = uni(rng);
    p.push_back(c.probability(s));
    held.push_back(uni(rng) < 1 / (1 + std::exp(-(12 * s - 6))));
  }
  for (const ReliabilityBin& b : reliabilityDiagram(p, held, 10)) {
    ASSERT_GT(b.count, 200);
    EXPECT_NEAR(b.observed, b.mean_predicted, 0.04) << "bin " << b.lower << "-" << b.upper;
  }
}

TEST(ScoreCalibration, UnfittedIsTheScoreAndFittedRoundTrips)
{
  const ScoreCalibration none;
  EXPECT_DOUBLE_EQ(none.probability(0.7), 0.7);
  EXPECT_DOUBLE_EQ(none.probability(1.7), 1.0);
  std::vector<double> s{0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.35, 0.65};
  std::vector<bool> c{false, false, false, true, false, true, true, true, true, false, true};
  ScoreCalibration fit = fitScoreCalibration(s, c);
  fit.source = "test";
  const std::string path = ::testing::TempDir() + "calibration.json";
  fit.save(path);
  const ScoreCalibration back = ScoreCalibration::load(path);
  EXPECT_DOUBLE_EQ(back.slope, fit.slope);
  EXPECT_DOUBLE_EQ(back.offset, fit.offset);
  EXPECT_EQ(back.samples, 11);
  EXPECT_EQ(back.source, "test");
  EXPECT_TRUE(back.fitted);
}

TEST(ScoreCalibration, BadInputIsRefusedByName)
{
  using test::expectErrorMentioning;
  expectErrorMentioning([] { fitScoreCalibration({0.1, 0.2}, {true}); }, {"2 scores", "1 labels"});
  expectErrorMentioning([] { fitScoreCalibration({0.1, 0.2}, {true, false}); }, {"at least 10"});
  expectErrorMentioning([] { fitScoreCalibration(std::vector<double>(12, 0.5), std::vector<bool>(12, true)); },
                        {"every pose is right"});
  std::vector<double> nan_scores(12, 0.5);
  nan_scores[3] = std::nan("");
  std::vector<bool> mixed(12, true);
  mixed[0] = false;
  expectErrorMentioning([&] { fitScoreCalibration(nan_scores, mixed); }, {"score 3", "not finite"});
  expectErrorMentioning([] { ScoreCalibration().save(::testing::TempDir() + "never.json"); }, {"not fitted"});
  EXPECT_FALSE(std::filesystem::exists(::testing::TempDir() + "never.json"));

  const std::string dir = ::testing::TempDir();
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + name) << text;
    return dir + name;
  };
  expectErrorMentioning([&] { ScoreCalibration::load(dir + "missing.json"); }, {"missing.json", "cannot be read"});
  expectErrorMentioning([&] { ScoreCalibration::load(write("garbage.json", "{nope")); }, {"garbage.json", "not JSON"});
  expectErrorMentioning([&] { ScoreCalibration::load(write("foreign.json", "{\"slope\": 1}")); },
                        {"foreign.json", "not a score calibration"});
  expectErrorMentioning(
      [&] { ScoreCalibration::load(write("noslope.json", "{\"format\": \"hocp-score-calibration\", \"offset\": 1}")); },
      {"noslope.json", "\"slope\""});
  expectErrorMentioning([&] { reliabilityDiagram({0.5}, {true}, 0); }, {"bins"});
}

} // namespace

namespace {
using namespace hocp;

// ---- evaluation ------------------------------------------------------------------------

/** Two images: in the first, object 1 twice (one of them 30% visible) and object 2 once; in
 *  the second, object 1 once (5% visible: not a target). */
std::vector<ImageEstimates> evaluationImages()
{
  const double inf = std::numeric_limits<double>::infinity();
  ImageEstimates a;
  a.truth = {{1, 0.9}, {1, 0.3}, {2, 0.6}};
  a.estimates = {
      {1, 0.9, 0.9, {0.02, 0.5, inf}}, // right: instance 0
      {1, 0.8, 0.8, {0.04, 0.3, inf}}, // instance 0 is taken, 0.3 is too far: wrong
      {2, 0.7, 0.7, {inf, inf, 0.09}}, // right: instance 2
      {1, 0.4, 0.4, {0.5, 0.05, inf}}, // right: instance 1, but ranked third for object 1
  };
  ImageEstimates b;
  b.truth = {{1, 0.05}};
  b.estimates = {{1, 0.6, 0.6, {0.01}}, // matched to an instance that is no target: neither way
                 {2, 0.5, 0.5, {}}};    // no object 2 here: wrong
  return {a, b};
}

TEST(DetectionEvaluation, MatchesBestConfidenceFirstToTheNearestFreeInstance)
{
  const auto images = evaluationImages();
  EXPECT_EQ(matchEstimates(images[0]), (std::vector<int>{0, -1, 2, 1}));
  EXPECT_EQ(matchEstimates(images[1]), (std::vector<int>{0, -1}));
}

TEST(DetectionEvaluation, LocalizationTakesAsManyEstimatesAsTargets)
{
  const LocalizationStats s = localizationStats(evaluationImages());
  // Targets: instances 0, 1, 2 of image a (b's is 5% visible). Object 1 has two targets in
  // a, so its two best estimates count: instance 0 found, the second estimate wrong, the
  // third (which would find instance 1) not taken.
  EXPECT_EQ(s.targets, 3);
  EXPECT_EQ(s.found, 2);
  EXPECT_EQ(s.per_object.at(1), std::make_pair(1, 2));
  EXPECT_EQ(s.per_object.at(2), std::make_pair(1, 1));
  EXPECT_EQ(s.per_visibility[0], std::make_pair(0, 1)); // the 30% visible one
  EXPECT_EQ(s.per_visibility[1], std::make_pair(1, 1));
  EXPECT_EQ(s.per_visibility[2], std::make_pair(1, 1));
  EXPECT_EQ(localizationFound(evaluationImages()[0]), (std::vector<bool>{true, false, true}));
  EXPECT_EQ(localizationFound(evaluationImages()[1]), (std::vector<bool>{false})); // no target
}

TEST(DetectionEvaluation, PrecisionAndRecallAtAThreshold)
{
  const auto images = evaluationImages();
  const DetectionPoint all = detectionAt(images, 0.0);
  EXPECT_EQ(all.targets, 3);
  EXPECT_EQ(all.true_positives, 3);  // instances 0, 2 and 1
  EXPECT_EQ(all.false_positives, 2); // a's second estimate, b's object 2
  EXPECT_DOUBLE_EQ(all.precision(), 0.6);
  EXPECT_DOUBLE_EQ(all.recall(), 1.0);
  const DetectionPoint high = detectionAt(images, 0.75);
  EXPECT_EQ(high.true_positives, 1);
  EXPECT_EQ(high.false_positives, 1);
  // Precision 1 holds only above the 0.8 estimate: from 0.9 up.
  EXPECT_DOUBLE_EQ(thresholdForPrecision(images, 1.0), 0.9);
  // Precision by threshold, from the top: 0.9: 1/1, 0.8: 1/2, 0.7: 2/3, 0.6: 2/3 (b's match
  // counts neither way), 0.5: 2/4, 0.4: 3/5. Every one holds 0.5; 0.55 fails at 0.8.
  EXPECT_DOUBLE_EQ(thresholdForPrecision(images, 0.5), 0.4);
  EXPECT_DOUBLE_EQ(thresholdForPrecision(images, 0.55), 0.9);
  EXPECT_TRUE(std::isinf(thresholdForPrecision({}, 0.9)));
}

} // namespace

namespace {
using namespace hocp;

TEST_F(DetectTest, ThePclClassDetectsInAnOrganizedCloud)
{
  const TableScene s = makeTableScene(*objects_, {{0, 0.0, 0.0, 40}});
  pcl::HoughForestDetection<pcl::PointXYZ> detection(sceneOptions());
  std::vector<DetectedInstance> found;
  EXPECT_FALSE(detection.detect(found));
  EXPECT_NE(detection.getFailureReason().find("addForest"), std::string::npos);
  detection.addForest(1, (*forests_)[0]);
  EXPECT_FALSE(detection.detect(found));
  EXPECT_NE(detection.getFailureReason().find("setInputCloud"), std::string::npos);
  // The cloud's camera is fitted to its points: the same instance as from the depth image.
  detection.setInputCloud(depthToCloud(s.depth, s.K));
  ASSERT_TRUE(detection.detect(found)) << detection.getFailureReason();
  ASSERT_EQ(found.size(), 1u);
  EXPECT_LT(addError(s, 0, found[0].pose), 0.1);
  EXPECT_EQ(found[0].obj_id, 1);
  // An unorganized cloud is refused with the reason.
  auto flat = depthToCloud(s.depth, s.K);
  flat->width = std::uint32_t(flat->size());
  flat->height = 1;
  detection.setInputCloud(flat);
  EXPECT_FALSE(detection.detect(found));
  EXPECT_NE(detection.getFailureReason().find("organized"), std::string::npos);
}

} // namespace
