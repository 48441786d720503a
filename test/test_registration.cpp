// The iterative Hough forest end to end: a small forest trained on the generated demo
// object recovers known poses in clean and in cluttered, occluded renders.
#include <hocp/registration/ihf.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/synthetic.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>

using namespace hocp;

namespace {

IhfTrainingOptions smallTraining() { return IhfTrainingOptions::quick(0.8); }

// One forest for the whole suite: training is the slow part.
const std::shared_ptr<IhfModel>& demoForest()
{
  static std::shared_ptr<IhfModel> model = [] {
    IhfTrainingStats stats;
    auto m = trainIhf(makeDemoObject(), smallTraining(), {}, &stats);
    std::printf("[ forest ] %zu views, %zu patches, %.1f s views, %.1f s trees\n", stats.views,
                stats.patches, stats.seconds_views, stats.seconds_trees);
    return m;
  }();
  return model;
}

double rotationErrorDeg(const Pose& a, const Pose& b)
{
  const Eigen::AngleAxisd d(a.linear().transpose() * b.linear());
  return std::abs(d.angle()) * 180.0 / M_PI;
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
  EXPECT_NE(r.error.find("metres"), std::string::npos) << r.error;
  r = est.estimate(mm, K, Box{700, 500, 50, 50}); // outside the image
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("no pixel inside"), std::string::npos) << r.error;
  r = est.estimate(DepthImage(10, 10, 0.5f), K, Box{0, 0, 5, 5}); // wrong size
  EXPECT_FALSE(r.ok);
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
  for (const auto& it : r.iterations) {
    std::printf("[ timing ] features %.1f ms, forest %.1f ms, modes %.1f ms, total %.1f ms, %zu patches\n",
                it.seconds_features * 1e3, it.seconds_forest * 1e3, it.seconds_modes * 1e3, it.seconds * 1e3,
                it.patches);
    EXPECT_GT(it.patches, 0u);
    EXPECT_LE(it.seconds_features + it.seconds_forest + it.seconds_modes, it.seconds + 1e-6);
  }
}
