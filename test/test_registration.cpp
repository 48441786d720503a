// The iterative Hough forest end to end: a small forest trained on the generated demo
// object recovers known poses in clean and in cluttered, occluded renders.
#include <hocp/ml/forest_io.h>
#include <hocp/refine/hypothesis_pool.h>
#include <hocp/registration/ihf.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/synthetic.h>

#include "../registration/src/patches_to_store.h" // the packer (as bench/bench_forest.cpp)
#include "test_util.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <thread>

using namespace hocp;
using hocp::test::expectErrorMentioning;
using hocp::test::rotationErrorDeg;

namespace {

IhfTrainingOptions smallTraining() { return IhfTrainingOptions::quick(0.8); }

// One forest for the whole suite: training is the slow part.
const std::shared_ptr<IhfModel>& demoForest()
{
  static std::shared_ptr<IhfModel> model = [] {
    IhfTrainingStats stats;
    auto m = trainIhf(makeDemoObject(), smallTraining(), {}, &stats);
    std::printf("[ forest ] %zu views, %zu patches, %.1f s views, %.1f s trees\n", stats.views, stats.patches,
                stats.seconds_views, stats.seconds_trees);
    return m;
  }();
  return model;
}

struct PoseError {
  double rot_deg, trans_m;
};

PoseError registerScene(const ClutteredSceneOptions& so, const IhfOptions& io, IhfResult* out = nullptr)
{
  const Mesh object = makeDemoObject();
  const auto scene = makeClutteredScene(object, so);
  Box box = scene->object_box;
  const int mx = box.width / 10, my = box.height / 10; // the benchmark's 10% margin
  box = Box{box.x - mx, box.y - my, box.width + 2 * mx, box.height + 2 * my};
  const IhfEstimator est(demoForest(), io);
  const IhfResult r = est.estimate(scene->depth, scene->K, box);
  EXPECT_TRUE(r.ok) << r.error;
  if (out)
    *out = r;
  return {rotationErrorDeg(r.pose, scene->object_pose),
          (r.pose.translation() - scene->object_pose.translation()).norm()};
}

} // namespace

TEST(Ihf, RecoversPosesInCleanScenes)
{
  IhfOptions io;
  io.iterations = 0;
  int good = 0;
  const int n = 6;
  for (int s = 1; s <= n; ++s) {
    ClutteredSceneOptions so;
    so.seed = s;
    so.distractors = 0;
    so.occluder = false;
    so.table = false;
    const PoseError e = registerScene(so, io);
    std::printf("[ clean  ] seed %d: rotation %.1f deg, translation %.1f mm\n", s, e.rot_deg, e.trans_m * 1e3);
    good += e.rot_deg < 15 && e.trans_m < 0.016; // 0.1 of the ~16 cm diameter
  }
  EXPECT_GE(good, n - 1);
}

TEST(Ihf, ClutterRemovalWithTheTruePoseKeepsTheObjectAndDropsTheBackground)
{
  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = 4;
  const auto scene = makeClutteredScene(object, so);
  const Box box{scene->object_box.x - 30, scene->object_box.y - 30, scene->object_box.width + 60,
                scene->object_box.height + 60};
  const std::vector<Eigen::Vector3f> pts = depthToPoints(scene->depth, scene->K, box);
  DepthImage rendered;
  LabelImage labels;
  DepthRenderer(scene->K).render({RenderItem{&object, scene->object_pose, 1}}, rendered, &labels);
  for (bool silhouette : {false, true}) {
    IhfOptions io;
    io.silhouette_mask = silhouette;
    std::vector<Eigen::Vector3f> kept;
    ASSERT_TRUE(removeClutter(pts, box.clipped(640, 480), rendered, labels, io, kept));
    int obj = 0, obj_kept = 0, far = 0, far_kept = 0, other = 0, other_kept = 0;
    float zmin = 1e9f, zmax = 0;
    for (float z : rendered.data)
      if (z > 0) {
        zmin = std::min(zmin, z);
        zmax = std::max(zmax, z);
      }
    const Box b = box.clipped(640, 480);
    for (int y = 0; y < b.height; ++y)
      for (int x = 0; x < b.width; ++x) {
        const std::size_t i = std::size_t(y) * b.width + x;
        if (!std::isfinite(pts[i].z()))
          continue;
        const bool is_kept = std::isfinite(kept[i].z());
        const int label = scene->labels(b.x + x, b.y + y);
        if (label == 1) {
          ++obj;
          obj_kept += is_kept;
        }
        else if (pts[i].z() > zmax * 1.03f || pts[i].z() < zmin * 0.97f) {
          ++far;
          far_kept += is_kept;
        }
        else {
          ++other;
          other_kept += is_kept;
        }
      }
    EXPECT_EQ(obj_kept, obj) << "every visible object pixel lies in the hypothesis' range";
    EXPECT_GT(far, 100);
    EXPECT_EQ(far_kept, 0) << "pixels outside [gamma psi1, beta psi2] are removed";
    if (silhouette) // the table beside the object is in range; only the silhouette drops it
      EXPECT_LT(other_kept, other);
    else
      EXPECT_EQ(other_kept, other);
  }
}

TEST(Ihf, BadInputGivesAReasonNotACrash)
{
  const IhfEstimator est(demoForest());
  const Intrinsics K = Intrinsics::linemod();
  DepthImage empty(K.width, K.height, 0.f);
  IhfResult r = est.estimate(empty, K, Box{100, 100, 50, 50});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("no valid depth"), std::string::npos) << r.error;
  DepthImage mm(K.width, K.height, 800.f); // millimetres instead of metres
  r = est.estimate(mm, K, Box{100, 100, 50, 50});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("millimetres given as metres"), std::string::npos) << r.error;
  // The reverse: 0.8 m stored as 0.8 "mm" and read with a millimetre scale (0.0008 m).
  DepthImage tiny(K.width, K.height, 0.0008f);
  r = est.estimate(tiny, K, Box{100, 100, 50, 50});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("metres stored where millimetres were expected"), std::string::npos) << r.error;
  // The median decides: a few far outliers (flying pixels) do not refuse metric depth...
  DepthImage outliers(K.width, K.height, 0.8f);
  for (int x = 100; x < 110; ++x)
    outliers(x, 100) = 5000.f;
  r = est.estimate(outliers, K, Box{100, 100, 50, 50});
  EXPECT_EQ(r.error.find("metres"), std::string::npos) << r.error;
  r = est.estimate(mm, K, Box{700, 500, 50, 50}); // outside the image
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("no pixel inside"), std::string::npos) << r.error;
  for (const Box& empty_box : {Box{100, 100, 0, 50}, Box{100, 100, 50, 0}, Box{100, 100, -5, 50}}) {
    r = est.estimate(DepthImage(K.width, K.height, 0.8f), K, empty_box);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(
        r.error.find("is empty (" + std::to_string(empty_box.width) + " x " + std::to_string(empty_box.height) + ")"),
        std::string::npos)
        << r.error;
    EXPECT_EQ(r.error.find("no pixel inside"), std::string::npos) << r.error;
  }
  r = est.estimate(DepthImage(10, 10, 0.5f), K, Box{0, 0, 5, 5}); // wrong size
  EXPECT_FALSE(r.ok);
}

TEST(Ihf, DegenerateCropsGiveAReasonOrAFinitePose)
{
  const IhfEstimator est(demoForest());
  const Intrinsics K = Intrinsics::linemod();
  const DepthImage flat(K.width, K.height, 0.8f); // a wall facing the camera
  // A one-pixel-wide box: its points lie on a line.
  IhfResult r = est.estimate(flat, K, Box{300, 200, 1, 80});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("on a line"), std::string::npos) << r.error;
  // One point repeated over the whole box (an organized cloud).
  std::vector<Eigen::Vector3f> same(std::size_t(K.width) * K.height,
                                    Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
  for (int y = 200; y < 260; ++y)
    for (int x = 300; x < 360; ++x)
      same[std::size_t(y) * K.width + x] = Eigen::Vector3f(0.01f, -0.02f, 0.8f);
  r = est.estimate(PointsView::of(same, K.width, K.height), K, Box{300, 200, 60, 60});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("at one point"), std::string::npos) << r.error;
  // Points on a 3D line across the box (not a pixel column).
  for (int y = 200; y < 260; ++y)
    for (int x = 300; x < 360; ++x) {
      const float s = float((y - 200) * 60 + (x - 300)) / 3600.f;
      same[std::size_t(y) * K.width + x] = Eigen::Vector3f(-0.05f + 0.1f * s, 0.02f * s, 0.75f + 0.1f * s);
    }
  r = est.estimate(PointsView::of(same, K.width, K.height), K, Box{300, 200, 60, 60});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("on a line"), std::string::npos) << r.error;
  // A plane (fronto-parallel, then tilted): a finite pose or a reason, never NaN.
  DepthImage tilted(K.width, K.height, 0.f);
  for (int y = 0; y < K.height; ++y)
    for (int x = 0; x < K.width; ++x)
      tilted(x, y) = 0.7f + 0.0004f * float(x);
  for (const DepthImage* plane : {&flat, static_cast<const DepthImage*>(&tilted)}) {
    r = est.estimate(*plane, K, Box{260, 180, 120, 120});
    std::printf("[ plane  ] %s\n", r.ok ? "a finite pose" : r.error.c_str());
    if (r.ok) {
      EXPECT_TRUE(r.pose.matrix().allFinite());
      EXPECT_TRUE(std::isfinite(r.score));
    }
    else
      EXPECT_FALSE(r.error.empty());
  }
}

namespace {

/** A clean scene of the demo object turned about the camera centre so that its centre
 *  projects to image column `column` (the same appearance, seen along another ray): the
 *  depth, the true pose and the object's pixel bounds. */
struct TurnedScene {
  Intrinsics K;
  DepthImage depth;
  Pose truth;
  Pose untouched;       ///< the pose before the turn
  Eigen::Matrix3d turn; ///< camera-frame rotation from the untouched pose to the truth
  int x0 = 0, x1 = -1, y0 = 0, y1 = -1;
};

TurnedScene objectTurnedToColumn(double column)
{
  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = 2;
  so.table = false;
  so.distractors = 0;
  so.occluder = false;
  const auto scene = makeClutteredScene(object, so);
  TurnedScene t;
  t.K = scene->K;
  const Intrinsics& K = t.K;
  const Eigen::Vector3d c = scene->object_pose.translation();
  const Eigen::Vector3d target = K.backproject(column - K.pixel_center, K.project(c).y() - K.pixel_center, 1.0);
  t.turn = Eigen::Quaterniond::FromTwoVectors(c, target).toRotationMatrix();
  Pose turn = Pose::Identity();
  turn.linear() = t.turn;
  t.untouched = scene->object_pose;
  t.truth = turn * scene->object_pose;
  LabelImage labels;
  DepthRenderer(K).render({RenderItem{&object, t.truth, 1}}, t.depth, &labels);
  t.x0 = K.width;
  t.y0 = K.height;
  for (int y = 0; y < K.height; ++y)
    for (int x = 0; x < K.width; ++x)
      if (labels(x, y)) {
        t.x0 = std::min(t.x0, x);
        t.x1 = std::max(t.x1, x);
        t.y0 = std::min(t.y0, y);
        t.y1 = std::max(t.y1, y);
      }
  return t;
}

} // namespace

TEST(Ihf, BoxPartlyOutsideTheImageIsClippedAndStillRegisters)
{
  // The object near the left edge of the image; the box then reaches past it.
  const TurnedScene s = objectTurnedToColumn(75);
  const Intrinsics& K = s.K;
  ASSERT_GT(s.x0, 0) << "the object itself is wholly in view";
  ASSERT_LT(s.x0, 40);
  const int m = (s.y1 - s.y0) / 10;
  const Box box{s.x0 - 60, s.y0 - m, s.x1 - s.x0 + 60 + m, s.y1 - s.y0 + 2 * m};
  ASSERT_LT(box.x, 0);
  const IhfResult r = IhfEstimator(demoForest()).estimate(s.depth, K, box);
  ASSERT_TRUE(r.ok) << r.error;
  std::printf("[ clip   ] box x %d..%d clipped at 0: rotation %.1f deg, translation %.1f mm\n", box.x,
              box.x + box.width, rotationErrorDeg(r.pose, s.truth),
              (r.pose.translation() - s.truth.translation()).norm() * 1e3);
  EXPECT_LT((r.pose.translation() - s.truth.translation()).norm(), 0.03);
  EXPECT_LT(rotationErrorDeg(r.pose, s.truth), 20.0);
  EXPECT_EQ(r.kept.width, box.clipped(K.width, K.height).width) << "the mask is of the clipped box";
}

// The object turned 20-odd degrees off the optical axis looks as it did on the axis. With
// the ray correction the votes are turned onto its ray and the rotation is found; without
// it (the paper's inference) the rotation found is the one of the view it looks like, so
// the error is about the angle off the axis.
TEST(Ihf, RayCorrectionTurnsTheVotesOntoTheTargetsRay)
{
  const TurnedScene s = objectTurnedToColumn(120);
  const int m = (s.y1 - s.y0) / 10;
  const Box box{s.x0 - m, s.y0 - m, s.x1 - s.x0 + 2 * m, s.y1 - s.y0 + 2 * m};
  ASSERT_GE(box.x, 0);
  IhfOptions on, off;
  on.ray_correction = true;
  off.ray_correction = false;
  const IhfResult with = IhfEstimator(demoForest(), on).estimate(s.depth, s.K, box);
  const IhfResult without = IhfEstimator(demoForest(), off).estimate(s.depth, s.K, box);
  ASSERT_TRUE(with.ok) << with.error;
  ASSERT_TRUE(without.ok) << without.error;
  const double err_with = rotationErrorDeg(with.pose, s.truth), err_without = rotationErrorDeg(without.pose, s.truth);
  // Without the correction the rotation found is the one the object would have if the
  // camera turned to put it on the axis (how the training views saw it).
  Pose on_axis = s.truth;
  on_axis.linear() =
      Eigen::Quaterniond::FromTwoVectors(s.truth.translation(), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      s.truth.linear();
  const double ray_angle_deg = rotationErrorDeg(on_axis, s.truth);
  std::printf("[ ray    ] %.1f deg off the axis: rotation error %.1f deg with the correction, %.1f without "
              "(%.1f from the on-axis rotation)\n",
              ray_angle_deg, err_with, err_without, rotationErrorDeg(without.pose, on_axis));
  EXPECT_LT(err_with, 10.0);
  ASSERT_GT(ray_angle_deg, 15.0);
  EXPECT_GT(err_without, 0.6 * ray_angle_deg);
  EXPECT_LT(rotationErrorDeg(without.pose, on_axis), 10.0);
}

TEST(Ihf, DepthInAnotherUnitOrABoxForAnotherObjectIsFlagged)
{
  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = 2;
  const auto scene = makeClutteredScene(object, so);
  Box box = scene->object_box;
  const int mx = box.width / 10, my = box.height / 10; // the benchmark's 10% margin
  box = Box{box.x - mx, box.y - my, box.width + 2 * mx, box.height + 2 * my};
  const IhfEstimator est(demoForest(), IhfOptions{});
  const IhfResult ok = est.estimate(scene->depth, scene->K, box);
  EXPECT_TRUE(ok.ok) << ok.error;
  EXPECT_EQ(ok.warning, "");
  // Depth stored in 0.1 mm and read as millimetres: 8 m, inside the 5 cm - 20 m bounds.
  DepthImage far = scene->depth;
  for (float& z : far.data)
    z *= 10;
  const IhfResult r = est.estimate(far, scene->K, box);
  EXPECT_NE(r.warning.find("over ten times farther than the distances the forest was trained at"), std::string::npos)
      << r.warning;
  // The whole image as the box: several times the object's size at its depth.
  const IhfResult whole = est.estimate(scene->depth, scene->K, Box{0, 0, scene->K.width, scene->K.height});
  EXPECT_NE(whole.warning.find("times the object's"), std::string::npos) << whole.warning;
}

TEST(Ihf, ForestForAnotherDescriptorSizeIsRefused)
{
  IhfModel other = *demoForest();
  ASSERT_EQ(other.forest.templates().dims(), 128);
  other.options.hocp.d = 256; // the configuration says 256, the trees hold 128 bins
  expectErrorMentioning([&] { IhfEstimator est(std::make_shared<const IhfModel>(other)); }, {"d = 128", "d = 256"});
  other.options.hocp.d = 128;
  other.options.grid = 4;
  expectErrorMentioning([&] { IhfEstimator est(std::make_shared<const IhfModel>(other)); }, {"grid 8", "grid 4"});
  // A file whose header says another d than its trees.
  other.options.grid = 8;
  other.options.hocp.d = 256;
  const std::string path = testing::TempDir() + "/other_d.ihf";
  other.save(path);
  expectErrorMentioning([&] { IhfModel::load(path); }, {path, "d = 128", "d = 256"});
  std::remove(path.c_str());
}

TEST(Ihf, TrainingRefusesAMeshInTheWrongUnit)
{
  IhfTrainingOptions o = smallTraining();
  Mesh mm = makeDemoObject(); // ~16 cm, given in millimetres as if metres
  for (auto& v : mm.vertices)
    v *= 1000.f;
  mm.name = "demo_mm";
  Mesh tiny = makeDemoObject(); // a metres file read as millimetres: 0.16 mm across
  for (auto& v : tiny.vertices)
    v *= 0.001f;
  tiny.name = "demo_tiny";
  expectErrorMentioning([&] { trainIhf(mm, o); }, {"demo_mm", "probably in millimetres", "LengthUnit::Millimetres"});
  expectErrorMentioning([&] { trainIhf(tiny, o); }, {"demo_tiny", "probably in metres", "LengthUnit::Metres"});
}

TEST(Ihf, AForestFileWithAnUnknownChoiceIsRefusedByName)
{
  // The demo forest's file with its header's window changed to a name this build does not
  // know (a newer build's): refused, not read as the paper window.
  const std::string path = testing::TempDir() + "/choice.ihf", changed = testing::TempDir() + "/choice_new.ihf";
  demoForest()->save(path);
  ml::HoughForest forest;
  std::string blob;
  std::string header = ml::loadForest(path, forest, &blob);
  for (const char* key : {"\"window\":\"paper\"", "\"window\":\"fixed\""}) {
    const std::size_t at = header.find(key);
    if (at != std::string::npos)
      header.replace(at, std::strlen(key), "\"window\":\"adaptive\"");
  }
  ASSERT_NE(header.find("adaptive"), std::string::npos) << header;
  ml::saveForest(changed, forest, header, blob);
  hocp::test::expectErrorMentioning([&] { IhfModel::load(changed); }, {"choice_new.ihf", "'hocp/window' is 'adaptive'",
                                                                       "not one of fixed, paper", "newer build"});
}

TEST(Ihf, ForestFileRoundTripGivesTheSamePose)
{
  const std::string path = testing::TempDir() + "/demo.ihf";
  demoForest()->save(path);
  const auto back = IhfModel::load(path);
  EXPECT_EQ(back->info.name, demoForest()->info.name);
  EXPECT_DOUBLE_EQ(back->info.diameter, demoForest()->info.diameter);
  EXPECT_EQ(back->mesh.triangles.size(), demoForest()->mesh.triangles.size());
  EXPECT_EQ(back->options.N, smallTraining().N);
  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = 2;
  so.table = false;
  so.distractors = 0;
  so.occluder = false;
  const auto scene = makeClutteredScene(object, so);
  const IhfResult a = IhfEstimator(demoForest()).estimate(scene->depth, scene->K, scene->object_box);
  const IhfResult a2 = IhfEstimator(demoForest()).estimate(scene->depth, scene->K, scene->object_box);
  const IhfResult b = IhfEstimator(back).estimate(scene->depth, scene->K, scene->object_box);
  ASSERT_TRUE(a.ok && b.ok);
  EXPECT_TRUE(a.pose.isApprox(a2.pose, 1e-12)) << "inference is deterministic";
  EXPECT_TRUE(a.pose.isApprox(b.pose, 1e-12));
  // A truncated copy is refused with the file's name.
  std::string bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  const std::string cut = testing::TempDir() + "/cut.ihf";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_THROW(IhfModel::load(cut), Error);
}

TEST(Ihf, TimingBreakdownIsReported)
{
  ClutteredSceneOptions so;
  so.seed = 2;
  IhfOptions io;
  io.iterations = 1;
  IhfResult r;
  registerScene(so, io, &r);
  ASSERT_EQ(r.iterations.size(), 2u);
  double claimed = 0;
  for (const auto& it : r.iterations) {
    std::printf("[ timing ] features %.1f ms, forest %.1f ms, modes %.1f ms, total %.1f ms, removal after "
                "%.1f ms, %zu patches\n",
                it.seconds_features * 1e3, it.seconds_forest * 1e3, it.seconds_modes * 1e3, it.seconds * 1e3,
                it.seconds_removal * 1e3, it.patches);
    EXPECT_GT(it.patches, 0u);
    EXPECT_GT(it.seconds_features, 0);
    EXPECT_GT(it.seconds_forest, 0);
    EXPECT_LE(it.seconds_features + it.seconds_forest + it.seconds_modes, it.seconds + 1e-6);
    EXPECT_GT(it.seconds_verify, 0) << "verification is on by default";
    EXPECT_LE(it.seconds_verify, it.seconds_modes);
    claimed += it.seconds + it.seconds_removal;
  }
  // Clutter removal runs between the iterations, not after the last; every stage lies
  // within the whole estimate.
  EXPECT_GT(r.iterations[0].seconds_removal, 0);
  EXPECT_EQ(r.iterations[1].seconds_removal, 0);
  EXPECT_LE(claimed, r.seconds + 1e-6);
}

namespace {
// ADD of the pose against the truth over the object's vertices, as a fraction of its
// diameter (the benchmark's correctness measure: correct below 0.1).
double addFraction(const Pose& est, const Pose& truth)
{
  const Mesh object = makeDemoObject();
  double sum = 0;
  for (const auto& v : object.vertices)
    sum += (est * v.cast<double>() - truth * v.cast<double>()).norm();
  return sum / double(object.vertices.size()) / object.diameter();
}
} // namespace

namespace {
struct ClutterRun {
  int correct_k0 = 0, correct_k5 = 0;
  double capped_k0 = 0, capped_k5 = 0; ///< sums of ADD fractions capped at 1
};

// Registers the object in cluttered scenes of seeds 1..n (k = 5) and checks on the way
// that clutter removal only ever removes pixels.
ClutterRun registerClutteredScenes(int n, bool occluder, double occluder_height, const char* tag)
{
  const Mesh object = makeDemoObject();
  ClutterRun run;
  for (int s = 1; s <= n; ++s) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(s);
    so.occluder = occluder;
    so.occluder_height = occluder_height;
    const auto scene = makeClutteredScene(object, so);
    IhfResult r;
    registerScene(so, IhfOptions{}, &r);
    if (!r.ok)
      continue;
    const double e0 = addFraction(r.iterations.front().pose, scene->object_pose);
    const double e5 = addFraction(r.pose, scene->object_pose);
    std::printf("[%s] seed %d (%.0f%% visible): ADD %.3f diam at k = 0, %.3f at k = 5; pixels %zu -> %zu\n", tag, s,
                100 * scene->visible_fraction, e0, e5, r.iterations.front().pixels, r.iterations.back().pixels);
    run.correct_k0 += e0 < 0.1;
    run.correct_k5 += e5 < 0.1;
    run.capped_k0 += std::min(e0, 1.0); // one lost scene must not decide the mean
    run.capped_k5 += std::min(e5, 1.0);
    for (std::size_t k = 1; k < r.iterations.size(); ++k)
      EXPECT_LE(r.iterations[k].pixels, r.iterations[k - 1].pixels) << "removal only removes";
    // Each iteration's mask of what it saw: its pixels, within what the one before saw.
    for (std::size_t k = 0; k < r.iterations.size(); ++k) {
      const auto& seen = r.iterations[k].seen.data;
      EXPECT_EQ(std::size_t(std::count(seen.begin(), seen.end(), 1)), r.iterations[k].pixels) << k;
      if (k > 0)
        for (std::size_t i = 0; i < seen.size(); ++i)
          if (seen[i] && !r.iterations[k - 1].seen.data[i]) {
            ADD_FAILURE() << "iteration " << k << " saw pixel " << i << " that iteration " << k - 1 << " did not";
            break;
          }
    }
    // The output is the iteration output_iteration names: the best-scoring one (the last of
    // equals: a converged refinement repeats its pose).
    EXPECT_LT(r.output_iteration, r.iterations.size());
    if (r.output_iteration >= r.iterations.size())
      continue;
    EXPECT_EQ(r.pose.matrix(), r.iterations[r.output_iteration].pose.matrix());
    EXPECT_EQ(r.score, r.iterations[r.output_iteration].score);
    for (std::size_t k = 0; k < r.iterations.size(); ++k)
      EXPECT_TRUE(k > r.output_iteration ? r.iterations[k].score < r.score : r.iterations[k].score <= r.score) << k;
    EXPECT_LT(r.iterations.back().pixels, r.iterations.front().pixels) << "the table in the box was removed";
  }
  std::printf("[%s] correct %d/%d at k = 0, %d/%d at k = 5; mean capped ADD %.3f -> %.3f diam\n", tag, run.correct_k0,
              n, run.correct_k5, n, run.capped_k0 / n, run.capped_k5 / n);
  return run;
}
} // namespace

// Bounds: correct = ADD below 0.1 of the diameter, as in the benchmark. The test forest is
// small (N = 48, d = 128, 325 views); the LM-O forests are far larger.
TEST(Ihf, RecoversPosesAmongClutterAndRefinementDoesNotHurt)
{
  const int n = 8; // table and five distractors around the object, all of it visible
  const ClutterRun run = registerClutteredScenes(n, false, 0, "clutter ");
  EXPECT_GE(run.correct_k5, 5) << "most cluttered scenes are registered";
  EXPECT_LE(run.capped_k5, run.capped_k0 + 0.02 * n) << "refinement does not make the error worse on average";
}

TEST(Ihf, RecoversSomePosesBehindAnOccluder)
{
  // An occluder hides 0-30% of the object's height (60-85% of it stays visible). The small
  // forest is weak here (doc/registration.md): the bound is loose and states that.
  const ClutterRun run = registerClutteredScenes(8, true, 0.15, "occluded");
  EXPECT_GE(run.correct_k5, 2);
}

TEST(Ihf, DepthFitHasItsKnownValues)
{
  const Intrinsics K = Intrinsics::linemod();
  const Box box{100, 100, 20, 10};
  DepthImage rendered(K.width, K.height, 0.f);
  for (int y = 100; y < 110; ++y)
    for (int x = 100; x < 110; ++x) // the left half of the box is covered at 1 m
      rendered(x, y) = 1.0f;
  std::vector<Eigen::Vector3f> crop(200, Eigen::Vector3f(0, 0, 1.0f));
  EXPECT_NEAR(depthFit(crop, box, rendered, 0.01), 1.0, 1e-6) << "a perfect fit";
  for (auto& p : crop)
    p.z() = 1.005f; // half the tolerance behind: 1 - 0.5^2
  EXPECT_NEAR(depthFit(crop, box, rendered, 0.01), 0.75, 1e-3);
  for (auto& p : crop)
    p.z() = 0.9f; // an occluder in front everywhere: all misses
  EXPECT_EQ(depthFit(crop, box, rendered, 0.01), 0.0);
  for (int x = 0; x < 20; ++x) // no depth in the top row: those pixels do not count
    crop[std::size_t(x)].z() = std::numeric_limits<float>::quiet_NaN();
  for (int i = 20; i < 200; ++i)
    crop[std::size_t(i)].z() = 1.0f;
  EXPECT_NEAR(depthFit(crop, box, rendered, 0.01), 1.0, 1e-6);
  EXPECT_EQ(depthFit(crop, box, DepthImage(K.width, K.height, 0.f), 0.01), 0.0) << "nothing rendered";
  EXPECT_EQ(depthFit(std::vector<Eigen::Vector3f>(5), box, rendered, 0.01), 0.0) << "wrong crop size";
}

TEST(Ihf, VerificationPutsTheBestFittingHypothesisFirst)
{
  ClutteredSceneOptions so;
  so.seed = 3;
  IhfOptions io;
  io.iterations = 0;
  IhfResult r;
  registerScene(so, io, &r);
  ASSERT_TRUE(r.ok);
  ASSERT_FALSE(r.top.empty());
  EXPECT_DOUBLE_EQ(r.score, r.top.front().fit) << "with verify the score is the fit";
  for (const auto& h : r.top) {
    EXPECT_GE(h.fit, 0.0);
    EXPECT_LE(h.fit, 1.0);
    if (h.votes == r.top.front().votes) { // the strongest centre's rotations, ranked by fit
      EXPECT_LE(h.fit, r.top.front().fit);
    }
  }
  io.verify = false;
  registerScene(so, io, &r);
  EXPECT_DOUBLE_EQ(r.score, r.top.front().votes) << "without verify the score is the vote mass";
}

TEST(Ihf, ForestFileKeepsTheWeightOptions)
{
  IhfModel m = *demoForest();
  ASSERT_FALSE(m.options.hocp.needsWeights());
  const std::string plain = testing::TempDir() + "/plain.ihf";
  m.save(plain);
  EXPECT_FALSE(IhfModel::load(plain)->options.hocp.needsWeights()) << "no threshold stays no threshold";
  m.options.hocp.max_abs_weight = 1.25f;
  m.options.hocp.solver = WeightSolver::LeastSquares;
  const std::string path = testing::TempDir() + "/weights.ihf";
  m.save(path);
  const auto back = IhfModel::load(path);
  EXPECT_FLOAT_EQ(back->options.hocp.max_abs_weight, 1.25f);
  EXPECT_EQ(back->options.hocp.solver, WeightSolver::LeastSquares);
}

// The forest's patch store counts members: the |w|-weighted histogram would be trained as
// another descriptor than the file records. Training refuses it by name, and so does loading
// a file that records it. The farthest-member r_max is held (next test); a file that records
// it without the store's marker was trained by a build that binned it with the fixed r_max,
// and is refused.
TEST(Ihf, ADescriptorThePatchStoreCannotHoldIsRefusedByName)
{
  auto message = [](const auto& f) {
    try {
      f();
    }
    catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  IhfTrainingOptions farthest = IhfTrainingOptions::quick(0.8);
  farthest.hocp.r_max = RMaxMode::FarthestMember;
  EXPECT_NO_THROW(farthest.validate());
  IhfTrainingOptions weighted = IhfTrainingOptions::quick(0.8);
  weighted.hocp.weighting = HistogramWeighting::AbsWeight;
  EXPECT_NE(message([&] { weighted.validate(); }).find("weighting = abs_weight"), std::string::npos);
  IhfTrainingOptions thresholded = IhfTrainingOptions::quick(0.8);
  thresholded.hocp.max_abs_weight = 0.5f; // drops members only: the store holds it
  EXPECT_NO_THROW(thresholded.validate());

  // A farthest-member file without the marker, as a build before this one wrote it.
  IhfModel m = *demoForest();
  m.options.hocp.r_max = RMaxMode::FarthestMember;
  const std::string path = testing::TempDir() + "/farthest.ihf", old = testing::TempDir() + "/farthest_old.ihf";
  m.save(path);
  EXPECT_NO_THROW(IhfModel::load(path)) << "this build's file has the marker";
  ml::HoughForest forest;
  std::string blob;
  std::string header = ml::loadForest(path, forest, &blob);
  const std::string marker = ",\"farthest_shells_per_patch\":true";
  const std::size_t at = header.find(marker);
  ASSERT_NE(at, std::string::npos) << header;
  header.erase(at, marker.size());
  ml::saveForest(old, forest, header, blob);
  const std::string why = message([&] { IhfModel::load(old); });
  EXPECT_NE(why.find("r_max = farthest"), std::string::npos) << why;
  EXPECT_NE(why.find("train it again"), std::string::npos) << why;
  EXPECT_NE(why.find(old), std::string::npos) << why;
}

// The farthest-member r_max (the paper's rule) in the forest: every patch the store packs
// has exactly the extractor's histogram (its own shells, not the fixed ones), the two rules
// give other descriptors, and a forest trained with it registers the demo object.
TEST(Ihf, ThePatchStoreHoldsTheFarthestMemberDescriptor)
{
  const Mesh object = makeDemoObject();
  const Intrinsics K = Intrinsics::linemod();
  Pose pose = Pose::Identity();
  pose.translation() = Eigen::Vector3d(0.02, -0.01, 0.8);
  pose.linear() = Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  const std::vector<Eigen::Vector3f> pts = depthToPoints(DepthRenderer(K).render(object, pose), K);
  const PointsView view = PointsView::of(pts, K.width, K.height);
  std::vector<std::vector<float>> histograms[2];
  for (RMaxMode rule : {RMaxMode::Fixed, RMaxMode::FarthestMember}) {
    HoCPComputer computer;
    computer.normalization.N = 60;
    computer.normalization.phi = object.diameter(); // the depth gate
    computer.hocp.r_max = rule;
    computer.computeStride(view, 6);
    const PatchSet& patches = computer.patches();
    ml::PatchStore store(patches.d, 8);
    std::vector<int> ids;
    detail::PatchPacker packer;
    packer.add(patches, computer.extractor(), computer.normalization.N, store, ids);
    std::size_t valid = 0;
    for (std::size_t i = 0; i < patches.n; ++i) {
      if (!patches.valid[i])
        continue;
      ++valid;
      ASSERT_GE(ids[i], 0);
      std::vector<float> h(patches.histogram(i), patches.histogram(i) + patches.d);
      for (int k = 0; k < patches.d; ++k)
        ASSERT_EQ(float(store.histogram(ids[i])[k]), h[std::size_t(k)]) << "patch " << i << " bin " << k;
      histograms[rule == RMaxMode::FarthestMember].push_back(std::move(h));
    }
    ASSERT_GT(valid, 20u);
  }
  ASSERT_EQ(histograms[0].size(), histograms[1].size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < histograms[0].size(); ++i)
    differ += histograms[0][i] != histograms[1][i];
  EXPECT_GT(differ, histograms[0].size() / 2) << "the two r_max rules are two descriptors";

  IhfTrainingOptions o = smallTraining();
  o.hocp.r_max = RMaxMode::FarthestMember;
  const std::shared_ptr<const IhfModel> model = trainIhf(object, o);
  ClutteredSceneOptions so;
  so.seed = 2;
  so.table = false;
  so.distractors = 0;
  so.occluder = false;
  const auto scene = makeClutteredScene(object, so);
  const IhfResult r = IhfEstimator(model).estimate(scene->depth, scene->K, scene->object_box);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_LT((r.pose.translation() - scene->object_pose.translation()).norm(), 0.016) << "0.1 of the diameter";
  EXPECT_LT(rotationErrorDeg(r.pose, scene->object_pose), 15);
}

// The training options are declared once (one field table): every key set away from its
// default by text reads back as the same text, survives the .ihf file, and the table has
// no key or flag twice; bad keys and values are refused by name.
TEST(Ihf, TrainingOptionsDeclaredOnceReadBackThroughTextAndFile)
{
  const std::vector<std::pair<std::string, std::string>> changed = {
      {"views/level", "1"},
      {"views/min_elevation_deg", "-5.5"},
      {"views/max_elevation_deg", "80"},
      {"views/rolls_deg", "-20,0,20"},
      {"views/radii_m", "0.7,0.9"},
      {"camera/fx", "570.5"},
      {"camera/fy", "571.25"},
      {"camera/cx", "161.5"},
      {"camera/cy", "120.75"},
      {"camera/width", "320"},
      {"camera/height", "240"},
      {"camera/pixel_center", "0"},
      {"scales", "1,1.5"},
      {"patches_per_view", "40"},
      {"N", "48"},
      {"hocp/g", "0.4"},
      {"hocp/d", "128"},
      {"hocp/window", "paper"},
      {"hocp/depth_range", "column"},
      {"hocp/r_max", "farthest"},
      {"hocp/weighting", "count"},
      {"hocp/solver", "least_squares"},
      {"grid", "8"},
      {"forest/trees", "2"},
      {"forest/max_depth", "12"},
      {"forest/min_leaf", "9"},
      {"forest/subset_fraction", "0.7"},
      {"forest/templates", "11"},
      {"forest/thresholds", "7"},
      {"forest/max_split_samples", "900"},
      {"forest/depth_eps_cells", "1.5"},
      {"forest/seed", "77"},
      {"forest/class_split_probability", "0.25"},
      {"seed", "77"},
      {"clutter/occlusion", "0.5"},
      {"clutter/background_patches", "10"},
      {"clutter/scales", "1,1.25"},
  };
  const auto& fields = trainingOptionFields();
  ASSERT_EQ(fields.size(), changed.size()) << "a field without a value here";
  std::set<std::string> keys, flags;
  IhfTrainingOptions o;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    ASSERT_EQ(fields[i].key, changed[i].first);
    EXPECT_TRUE(keys.insert(fields[i].key).second) << fields[i].key;
    if (!fields[i].flag.empty())
      EXPECT_TRUE(flags.insert(fields[i].flag).second) << fields[i].flag;
    // (All but two: the store cannot hold abs_weight, and the demo forest's trees fix grid.)
    if (fields[i].key != "hocp/weighting" && fields[i].key != "grid")
      EXPECT_NE(trainingOptionText(o, fields[i].key), changed[i].second) << fields[i].key << " is at its default";
    setTrainingOption(o, changed[i].first, changed[i].second);
    EXPECT_EQ(trainingOptionText(o, changed[i].first), changed[i].second);
  }
  EXPECT_EQ(o.hocp.r_max, RMaxMode::FarthestMember);
  EXPECT_EQ(o.forest.templates, 11);
  EXPECT_EQ(o.clutter_scales, (std::vector<double>{1, 1.25}));

  IhfModel m = *demoForest(); // the options as the file records them
  m.options = o;
  const std::string path = testing::TempDir() + "/fields.ihf";
  m.save(path);
  const auto back = IhfModel::load(path);
  for (const auto& [key, value] : changed)
    EXPECT_EQ(trainingOptionText(back->options, key), value) << key;

  expectErrorMentioning([&] { setTrainingOption(o, "hocp/gg", "1"); }, {"'hocp/gg'", "hocp/g", "forest/trees"});
  expectErrorMentioning([&] { setTrainingOption(o, "forest/trees", "2.5", "--trees"); },
                        {"--trees", "'2.5' is not a whole number"});
  expectErrorMentioning([&] { setTrainingOption(o, "views/radii_m", "0.7,x"); }, {"views/radii_m", "'x'"});
  setTrainingOption(o, "views/radii_m", "0.7,0.9,"); // empty items skipped, as the apps' lists do
  EXPECT_EQ(o.views.radii, (std::vector<double>{0.7, 0.9}));
  expectErrorMentioning([&] { setTrainingOption(o, "views/radii_m", ","); }, {"views/radii_m", "no number"});
  expectErrorMentioning([&] { setTrainingOption(o, "seed", "18446744073709551616"); }, {"seed", "not a whole number"});
  expectErrorMentioning([&] { setTrainingOption(o, "seed", "-1"); }, {"seed", "not a whole number"});
  setTrainingOption(o, "seed", "18446744073709551615"); // read exactly, not through a double
  EXPECT_EQ(o.seed, std::numeric_limits<std::uint64_t>::max());
  expectErrorMentioning([&] { setTrainingOption(o, "N", "2147483648"); }, {"N", "not a whole number"});
  expectErrorMentioning([&] { setTrainingOption(o, "hocp/window", "wide"); }, {"'wide'", "fixed, paper"});
}

TEST(Ihf, TrainingDefaultsAreTheLmoWinnersAndQuickKeepsThePapersPatches)
{
  // doc/results.md: g = 1/3 with the fixed window won the LM-O study; the descriptor's own
  // defaults and the demo's quick() configuration keep the paper's g = 1/2 and window.
  const IhfTrainingOptions defaults;
  EXPECT_NEAR(defaults.hocp.g, 1.0 / 3.0, 1e-12);
  EXPECT_EQ(defaults.hocp.window, WindowMode::Fixed);
  const IhfTrainingOptions quick = IhfTrainingOptions::quick(0.8);
  EXPECT_DOUBLE_EQ(quick.hocp.g, 0.5);
  EXPECT_EQ(quick.hocp.window, WindowMode::PaperLiteral);
  const HoCPOptions descriptor;
  EXPECT_DOUBLE_EQ(descriptor.g, 0.5);
  EXPECT_EQ(descriptor.window, WindowMode::PaperLiteral);
  EXPECT_FALSE(IhfOptions().silhouette_mask);
  EXPECT_TRUE(IhfOptions().output_best);
}

TEST(Ihf, OptionsByName)
{
  IhfOptions o;
  setIhfOptions(o, "stride=4,psi1=0.95,removal=fresh,silhouette_mask=1,verify=0");
  EXPECT_EQ(o.stride, 4); // every value differs from its default
  EXPECT_DOUBLE_EQ(o.psi1, 0.95);
  EXPECT_EQ(o.removal, ClutterRemoval::Fresh);
  EXPECT_TRUE(o.silhouette_mask);
  EXPECT_FALSE(o.verify);
  EXPECT_THROW(setIhfOptions(o, "strides=6"), Error);
  EXPECT_THROW(setIhfOptions(o, "stride=6.5"), Error);
  EXPECT_THROW(setIhfOptions(o, "psi1=abc"), Error);
  EXPECT_THROW(setIhfOptions(o, "removal=sometimes"), Error);
  EXPECT_THROW(setIhfOptions(o, "stride"), Error);
  setIhfOptions(o, ""); // nothing to change
  EXPECT_EQ(o.stride, 4);
  EXPECT_FALSE(o.solver.has_value()) << "by default the solver the forest was trained with";
  setIhfOptions(o, "solver=exact");
  EXPECT_EQ(o.solver, WeightSolver::LeastSquares);
  setIhfOptions(o, "solver=trained");
  EXPECT_FALSE(o.solver.has_value());
  EXPECT_THROW(setIhfOptions(o, "solver=slow"), Error);
  setIhfOptions(o, "solver=least_squares"); // the .ihf header's name for exact
  EXPECT_EQ(o.solver, WeightSolver::LeastSquares);
}

// One table declares the options: every key is listed, an unknown key's error names them
// all, and the options written as text read back exactly.
TEST(Ihf, OptionsWrittenByNameReadBackExactly)
{
  const std::vector<std::string> keys = ihfOptionKeys();
  EXPECT_EQ(keys.size(), 26u);
  std::string why;
  try {
    IhfOptions o;
    setIhfOption(o, "strides", "6");
  }
  catch (const Error& e) {
    why = e.what();
  }
  for (const std::string& k : keys)
    EXPECT_NE(why.find(k), std::string::npos) << k << " is not in: " << why;

  IhfOptions changed; // every option away from its default
  setIhfOptions(changed, "iterations=3,iterate_below=0.55,psi1=0.951,psi2=1.0471,removal=fresh,silhouette_mask=1,"
                         "silhouette_dilation=4,output_best=0,stride=5,depth_gate=0,ray_correction=1,"
                         "translation_sigma=0.0812345678901234,rotation_sigma_deg=10.5,top_k=7,verify=0,"
                         "verify_rotations=2,verify_tolerance=0.3,pool_rotations=4,depth_seeds=2,seed_step=1.25,"
                         "seed_hypotheses=4,seed_below=0.5,foreground_mask=0.25,"
                         "converge_fraction=0.1,threads=2,solver=exact");
  const std::string text = ihfOptionsString(changed);
  IhfOptions back;
  setIhfOptions(back, text);
  EXPECT_EQ(ihfOptionsString(back), text);
  EXPECT_EQ(back.translation_sigma, 0.0812345678901234) << "a number reads back to the same double";
  EXPECT_EQ(back.removal, ClutterRemoval::Fresh);
  EXPECT_EQ(back.solver, WeightSolver::LeastSquares);
  EXPECT_EQ(back.threads, 2);
  EXPECT_FALSE(back.verify);
  EXPECT_NE(ihfOptionsString(IhfOptions{}), text) << "the defaults differ in every key";
  for (const std::string& k : keys) // and every key is written
    EXPECT_NE(text.find(k + "="), std::string::npos) << k;
}

// IhfOptions::validate() names the option out of range; setIhfOptions() checks the whole
// list once it is applied (psi1 may pass psi2's default on the way), and estimate()
// reports a bad option as its error instead of throwing.
TEST(Ihf, OptionsOutOfRangeAreNamed)
{
  EXPECT_NO_THROW(IhfOptions().validate());
  auto bad = [](const std::string& list, std::initializer_list<std::string> named) {
    IhfOptions o;
    hocp::test::expectErrorMentioning([&] { setIhfOptions(o, list); }, named);
  };
  bad("stride=0", {"stride = 0", ">= 1"});
  bad("iterations=-1", {"iterations = -1"});
  bad("psi1=1.2,psi2=1.1", {"psi1", "psi2"});
  bad("translation_sigma=0", {"translation_sigma"});
  bad("rotation_sigma_deg=-3", {"rotation_sigma_deg"});
  bad("verify_tolerance=0", {"verify_tolerance"});
  bad("converge_fraction=-0.5", {"converge_fraction"});
  bad("foreground_mask=1.5", {"foreground_mask"});
  bad("threads=300", {"threads"});
  bad("depth_seeds=-1", {"depth_seeds = -1"});
  bad("depth_seeds=17", {"depth_seeds = 17"});
  bad("depth_seeds=1,seed_step=0", {"seed_step"});
  bad("seed_hypotheses=0", {"seed_hypotheses = 0"});
  bad("seed_below=1.5", {"seed_below"});
  bad("iterate_below=-0.1", {"iterate_below"});
  IhfOptions unverified; // a tolerance that is not used is not checked
  EXPECT_NO_THROW(setIhfOptions(unverified, "verify=0,verify_tolerance=0"));
  IhfOptions o;
  setIhfOptions(o, "psi1=1.05,psi2=1.1"); // invalid after psi1 alone, valid after both
  EXPECT_DOUBLE_EQ(o.psi1, 1.05);

  IhfOptions zero_stride;
  zero_stride.stride = 0;
  const IhfEstimator est(demoForest(), zero_stride);
  ClutteredSceneOptions so;
  so.seed = 1;
  const auto scene = makeClutteredScene(makeDemoObject(), so);
  const IhfResult r = est.estimate(scene->depth, scene->K, scene->object_box);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stop, IhfStop::Failed);
  EXPECT_NE(r.error.find("stride = 0"), std::string::npos) << r.error;
}

TEST(Ihf, OneForestSharedByParallelThreadsGivesTheSequentialPoses)
{
  const Mesh object = makeDemoObject();
  std::vector<std::unique_ptr<ClutteredScene>> scenes;
  for (int s = 1; s <= 4; ++s) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(s);
    scenes.push_back(makeClutteredScene(object, so));
  }
  IhfOptions io;
  io.iterations = 2;
  const IhfEstimator est(demoForest(), io); // one estimator, one forest, shared
  std::vector<IhfResult> sequential, parallel(scenes.size());
  for (const auto& sc : scenes)
    sequential.push_back(est.estimate(sc->depth, sc->K, sc->object_box));
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < scenes.size(); ++i)
    threads.emplace_back([&, i] { parallel[i] = est.estimate(scenes[i]->depth, scenes[i]->K, scenes[i]->object_box); });
  for (auto& t : threads)
    t.join();
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    ASSERT_EQ(sequential[i].ok, parallel[i].ok);
    EXPECT_TRUE(sequential[i].pose.isApprox(parallel[i].pose, 1e-12)) << "scene " << i;
    EXPECT_EQ(sequential[i].score, parallel[i].score);
    EXPECT_EQ(sequential[i].iterations.size(), parallel[i].iterations.size());
  }
}

// IhfOptions::threads splits one registration over threads; gathered in order, every
// number is the one thread's: pose, score, every hypothesis of the pool, the per-pixel
// foreground and the pixels kept. Also with more threads than hypotheses, and with an
// estimator shared by callers that each use threads.
TEST(Ihf, OneRegistrationOnSeveralThreadsIsTheOneThreadResult)
{
  const Mesh object = makeDemoObject();
  std::vector<std::unique_ptr<ClutteredScene>> scenes;
  for (int s = 1; s <= 3; ++s) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(10 + s);
    scenes.push_back(makeClutteredScene(object, so));
  }
  IhfOptions one;
  one.iterations = 3;
  const auto same = [](const IhfResult& a, const IhfResult& b, const std::string& what) {
    ASSERT_TRUE(a.ok && b.ok) << what << ": " << a.error << b.error;
    EXPECT_EQ(a.pose.matrix(), b.pose.matrix()) << what;
    EXPECT_EQ(a.score, b.score) << what;
    ASSERT_EQ(a.pool.size(), b.pool.size()) << what;
    for (std::size_t i = 0; i < a.pool.size(); ++i) {
      EXPECT_EQ(a.pool[i].pose.matrix(), b.pool[i].pose.matrix()) << what << ", pool " << i;
      EXPECT_EQ(a.pool[i].fit, b.pool[i].fit) << what << ", pool " << i;
    }
    ASSERT_EQ(a.iterations.size(), b.iterations.size()) << what;
    for (std::size_t k = 0; k < a.iterations.size(); ++k)
      EXPECT_EQ(a.iterations[k].patches, b.iterations[k].patches) << what << ", iteration " << k;
    ASSERT_EQ(a.foreground.data.size(), b.foreground.data.size()) << what;
    for (std::size_t i = 0; i < a.foreground.data.size(); ++i)
      ASSERT_TRUE(a.foreground.data[i] == b.foreground.data[i] ||
                  (std::isnan(a.foreground.data[i]) && std::isnan(b.foreground.data[i])))
          << what << ", pixel " << i;
    EXPECT_EQ(a.kept.data, b.kept.data) << what;
  };
  for (int threads : {2, 3, 16}) {
    IhfOptions many = one;
    many.threads = threads;
    const IhfEstimator a(demoForest(), one), b(demoForest(), many);
    for (std::size_t s = 0; s < scenes.size(); ++s) {
      const auto& sc = *scenes[s];
      const IhfResult r1 = a.estimate(sc.depth, sc.K, sc.object_box);
      same(r1, b.estimate(sc.depth, sc.K, sc.object_box),
           std::to_string(threads) + " threads, scene " + std::to_string(s));
      EXPECT_GT(r1.iterations[0].patches, 10u);
    }
  }
  // Two callers at once, each on two threads, through one estimator.
  IhfOptions two = one;
  two.threads = 2;
  const IhfEstimator shared(demoForest(), two), single(demoForest(), one);
  std::vector<IhfResult> out(scenes.size());
  std::vector<std::thread> callers;
  for (std::size_t s = 0; s < scenes.size(); ++s)
    callers.emplace_back([&, s] { out[s] = shared.estimate(scenes[s]->depth, scenes[s]->K, scenes[s]->object_box); });
  for (auto& t : callers)
    t.join();
  for (std::size_t s = 0; s < scenes.size(); ++s)
    same(single.estimate(scenes[s]->depth, scenes[s]->K, scenes[s]->object_box), out[s],
         "shared, scene " + std::to_string(s));
  IhfOptions bad;
  EXPECT_THROW(setIhfOptions(bad, "threads=-1"), Error);
  setIhfOptions(bad, "threads=0");
  EXPECT_EQ(bad.threads, 0);
}

// Held back (IhfOptions::iterate_below), estimate() runs iteration 0 alone, and refine()
// runs the refinement iterations exactly when iteration 0's refined pool scores below
// iterate_below. Then the result is the one estimate() gives with every iteration, member
// for member; else it is iteration 0's.
TEST(Ihf, HeldBackIterationsRunOnlyWhenIterationZeroScoresLow)
{
  const Mesh object = makeDemoObject();
  const auto samples = refinementSamples(*demoForest());
  const double diameter = object.diameter();
  // Without seeds, with the seeds held back (the refining default) and with them voted by
  // estimate() (seed_below = 0): the held-back pool keeps its seeds in place.
  IhfOptions no_seeds, seeded_always = refiningIhfOptions();
  seeded_always.seed_below = 0;
  for (const IhfOptions& base : {no_seeds, refiningIhfOptions(), seeded_always}) {
    IhfOptions all = base, k0 = base, held = base;
    all.iterate_below = k0.iterate_below = 0;
    k0.iterations = 0;
    held.iterate_below = 0.6;
    const IhfEstimator est_all(demoForest(), all), est_k0(demoForest(), k0), est_held(demoForest(), held);
    int iterated = 0, accepted = 0;
    for (int s = 1; s <= 8; ++s) {
      ClutteredSceneOptions so;
      so.seed = std::uint64_t(s);
      if (s % 2 == 0) { // behind an occluder: iteration 0 often fits it
        so.table = false;
        so.distractors = 0;
        so.occluder_gap = 0.12;
        so.occluder_width = 0.22;
        so.occluder_height = 0.3;
      }
      const auto scene = makeClutteredScene(object, so);
      const Box box = scene->object_box;
      IhfResult ra = est_all.estimate(scene->depth, scene->K, box), r0 = est_k0.estimate(scene->depth, scene->K, box);
      IhfResult rh = est_held.estimate(scene->depth, scene->K, box);
      ASSERT_TRUE(ra.ok && r0.ok && rh.ok) << ra.error << r0.error << rh.error;
      EXPECT_EQ(rh.stop, IhfStop::HeldBack);
      ASSERT_EQ(rh.iterations.size(), 1u);
      ASSERT_EQ(rh.pool.size(), r0.pool.size()) << "iteration 0's pool";
      EXPECT_EQ(rh.seeded, r0.seeded);
      const auto m0 = est_k0.refine(scene->depth, scene->K, box, *samples, diameter, {}, r0);
      const auto ma = est_all.refine(scene->depth, scene->K, box, *samples, diameter, {}, ra);
      const auto mh = est_held.refine(scene->depth, scene->K, box, *samples, diameter, {}, rh);
      ASSERT_FALSE(m0.empty() || ma.empty() || mh.empty());
      // (With seeds held back, k0's refine() may have voted them: its first pass decides.)
      const bool low = (r0.seconds_seeds > 0 && base.seed_below > 0) || m0.front().score.score < held.iterate_below;
      const IhfResult& want = low ? ra : r0;
      const std::vector<PoolMember>& want_members = low ? ma : m0;
      (low ? iterated : accepted) += 1;
      const std::string where = "seeds " + std::to_string(base.depth_seeds) + ", seed_below " +
                                std::to_string(base.seed_below) + ", scene " + std::to_string(s);
      EXPECT_EQ(rh.stop, low ? ra.stop : IhfStop::HeldBack) << where;
      ASSERT_EQ(rh.iterations.size(), want.iterations.size()) << where;
      for (std::size_t k = 0; k < want.iterations.size(); ++k)
        EXPECT_EQ(rh.iterations[k].pose.matrix(), want.iterations[k].pose.matrix()) << where << ", iteration " << k;
      EXPECT_EQ(rh.pose.matrix(), want.pose.matrix()) << where;
      EXPECT_EQ(rh.output_iteration, want.output_iteration) << where;
      EXPECT_EQ(rh.kept.data, want.kept.data) << where << ": the pixels left at the end";
      EXPECT_EQ(rh.seeded, want.seeded) << where;
      ASSERT_EQ(rh.pool.size(), want.pool.size()) << where;
      for (std::size_t i = 0; i < rh.pool.size(); ++i)
        EXPECT_EQ(rh.pool[i].pose.matrix(), want.pool[i].pose.matrix()) << where << ", member " << i;
      ASSERT_EQ(mh.size(), want_members.size()) << where;
      for (std::size_t i = 0; i < mh.size(); ++i) {
        EXPECT_EQ(mh[i].pose.matrix(), want_members[i].pose.matrix()) << where << ", refined member " << i;
        EXPECT_EQ(mh[i].score.score, want_members[i].score.score) << where;
      }
      const std::size_t iterations = rh.iterations.size();
      est_held.refine(scene->depth, scene->K, box, *samples, diameter, {}, rh);
      EXPECT_EQ(rh.iterations.size(), iterations) << "the iterations run once per result";
      std::printf("[ held back ] %s (%.0f%% visible): iteration 0's refined pool (its seeds too) scores %.3f: %s\n",
                  where.c_str(), 100 * scene->visible_fraction, m0.front().score.score, low ? "iterated" : "accepted");
    }
    EXPECT_GE(iterated, 1) << "some scene needs the iterations";
    EXPECT_GE(accepted, 1) << "some scene does not";
  }

  // Off by default: estimate() alone runs every iteration.
  EXPECT_EQ(IhfOptions{}.iterate_below, 0);
  EXPECT_EQ(refiningIhfOptions().iterate_below, kRefinedIterateBelow);

  // A result refine() cannot resume (not held back as estimate() leaves it: a trimmed pool)
  // is refined as it is, without reading past its pool.
  IhfOptions held = refiningIhfOptions();
  const IhfEstimator est(demoForest(), held);
  ClutteredSceneOptions so;
  so.seed = 2;
  const auto scene = makeClutteredScene(object, so);
  IhfResult r = est.estimate(scene->depth, scene->K, scene->object_box);
  ASSERT_TRUE(r.ok);
  ASSERT_EQ(r.stop, IhfStop::HeldBack);
  r.pool.resize(1);
  r.seeded = 5; // more than the pool holds after the top
  EXPECT_NO_THROW(est.refine(scene->depth, scene->K, scene->object_box, *samples, diameter, {}, r));
  EXPECT_EQ(r.iterations.size(), 1u);
}

// A wide occluder about one diameter in front of the object hides its lower part and fills
// most of the box, so the depth gate (centred on the box's median depth) keeps the occluder
// and drops most of the object: no pool member comes near it. One depth seed, a diameter
// behind the median, votes on the object alone, and the refined pool's best is then right
// in several scenes. The seeds only add to the pool (the estimator's own pose is the same),
// and held back (IhfOptions::seed_below) refine() votes them exactly when the pool without
// them scores below the threshold, to the pool voted with them.
TEST(Ihf, DepthSeedsBringTheObjectBehindAnOccluderIntoThePool)
{
  const Mesh object = makeDemoObject();
  const auto samples = refinementSamples(*demoForest());
  const double diameter = object.diameter();
  IhfOptions without_seeds, always, held_back;
  always.depth_seeds = held_back.depth_seeds = 1;
  always.seed_below = 0; // estimate() votes them
  ASSERT_GT(held_back.seed_below, 0) << "held back by default";
  const IhfEstimator est0(demoForest(), without_seeds), est1(demoForest(), always), est2(demoForest(), held_back);
  const int n = 8;
  int right_without = 0, right_with = 0, seeded = 0;
  for (int s = 1; s <= n; ++s) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(s);
    so.table = false;
    so.distractors = 0;
    so.occluder_gap = 0.12;
    so.occluder_width = 0.22; // wider than the object
    so.occluder_height = 0.3; // 15-45% of its height hidden
    const auto scene = makeClutteredScene(object, so);
    Box box = scene->object_box;
    const int mx = box.width / 10, my = box.height / 10; // the benchmark's 10% margin
    box = Box{box.x - mx, box.y - my, box.width + 2 * mx, box.height + 2 * my};
    std::vector<float> z;
    for (int y = box.y; y < box.y + box.height; ++y)
      for (int x = box.x; x < box.x + box.width; ++x)
        if (scene->depth(x, y) > 0)
          z.push_back(scene->depth(x, y));
    ASSERT_FALSE(z.empty());
    std::nth_element(z.begin(), z.begin() + std::ptrdiff_t(z.size() / 2), z.end());
    const double behind = (scene->object_pose.translation().z() - z[z.size() / 2]) / diameter;
    ASSERT_GT(behind, 0.8) << "scene " << s << ": the box's median depth is the occluder's";

    IhfResult r0 = est0.estimate(scene->depth, scene->K, box), r1 = est1.estimate(scene->depth, scene->K, box);
    IhfResult r2 = est2.estimate(scene->depth, scene->K, box);
    ASSERT_TRUE(r0.ok && r1.ok && r2.ok) << r0.error << r1.error << r2.error;
    EXPECT_EQ(r1.pose.matrix(), r0.pose.matrix()) << "the seeds add to the pool, not to the iterations";
    EXPECT_GT(r1.pool.size(), r0.pool.size());
    EXPECT_GT(r1.seconds_seeds, 0);
    EXPECT_EQ(r2.pool.size(), r0.pool.size()) << "held back, estimate() votes no seed";
    EXPECT_EQ(r2.seconds_seeds, 0);
    const auto m0 = est0.refine(scene->depth, scene->K, box, *samples, diameter, {}, r0);
    const auto m1 = est1.refine(scene->depth, scene->K, box, *samples, diameter, {}, r1);
    const auto m2 = est2.refine(scene->depth, scene->K, box, *samples, diameter, {}, r2);
    ASSERT_FALSE(m0.empty() || m1.empty() || m2.empty());
    const bool low = m0.front().score.score < held_back.seed_below;
    seeded += low;
    EXPECT_EQ(r2.seconds_seeds > 0, low) << "seeds exactly when the unseeded pool scores low";
    ASSERT_EQ(r2.pool.size(), (low ? r1 : r0).pool.size());
    for (std::size_t i = 0; i < r2.pool.size(); ++i) // the same pool, in the same order
      EXPECT_EQ(r2.pool[i].pose.matrix(), (low ? r1 : r0).pool[i].pose.matrix()) << "scene " << s << ", member " << i;
    const std::size_t before = r2.pool.size();
    est2.refine(scene->depth, scene->K, box, *samples, diameter, {}, r2);
    EXPECT_EQ(r2.pool.size(), before) << "the seeds are voted once per result";
    EXPECT_EQ(m2.front().pose.matrix(), (low ? m1 : m0).front().pose.matrix());
    const double e0 = addFraction(m0.front().pose, scene->object_pose);
    const double e1 = addFraction(m1.front().pose, scene->object_pose);
    right_without += e0 < 0.1;
    right_with += e1 < 0.1;
    std::printf("[ seeds ] scene %d (%.0f%% visible, %.1f d behind the median): pool %zu -> %zu with a seed, best "
                "%.3f -> %.3f d off (unseeded score %.3f)\n",
                s, 100 * scene->visible_fraction, behind, r0.pool.size(), r1.pool.size(), e0, e1,
                m0.front().score.score);
  }
  EXPECT_LE(right_without, 1) << "the gate keeps the occluder";
  EXPECT_GE(right_with, 3) << "a seed behind it finds the object";
  EXPECT_GE(seeded, 3) << "behind an occluder the unseeded pool scores low";

  // In full view the pool without seeds mostly scores high: then refine() votes none and
  // returns that pool's best.
  int skipped = 0;
  for (int s = 1; s <= 3; ++s) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(s);
    so.occluder = false;
    const auto scene = makeClutteredScene(object, so);
    const Box box = scene->object_box;
    IhfResult r0 = est0.estimate(scene->depth, scene->K, box), r2 = est2.estimate(scene->depth, scene->K, box);
    ASSERT_TRUE(r0.ok && r2.ok);
    const auto m0 = est0.refine(scene->depth, scene->K, box, *samples, diameter, {}, r0);
    const auto m2 = est2.refine(scene->depth, scene->K, box, *samples, diameter, {}, r2);
    ASSERT_FALSE(m0.empty() || m2.empty());
    if (m0.front().score.score < held_back.seed_below)
      continue;
    ++skipped;
    EXPECT_EQ(r2.seconds_seeds, 0);
    EXPECT_EQ(m2.front().pose.matrix(), m0.front().pose.matrix());
  }
  EXPECT_GE(skipped, 1);

  // Bad input never throws: a failed result has no pool to refine, and a depth image of
  // another size scores nothing and votes no seed.
  IhfResult failed;
  EXPECT_TRUE(est2.refine(DepthImage(4, 4, 0.f), Intrinsics::linemod(), Box{0, 0, 2, 2}, *samples, diameter, {}, failed)
                  .empty());
  ClutteredSceneOptions so;
  so.seed = 1;
  const auto scene = makeClutteredScene(object, so);
  IhfResult r = est2.estimate(scene->depth, scene->K, scene->object_box);
  ASSERT_TRUE(r.ok);
  const std::size_t before = r.pool.size();
  const DepthImage small(scene->depth.width / 2, scene->depth.height / 2, 0.f);
  std::vector<PoolMember> members;
  EXPECT_NO_THROW(members = est2.refine(small, scene->K, scene->object_box, *samples, diameter, {}, r));
  EXPECT_EQ(r.pool.size(), before);
  EXPECT_EQ(r.seconds_seeds, 0);
}
