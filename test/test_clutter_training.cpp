// Training on clutter (issue 15): cluttered training views, background patches and the
// foreground probability they teach the forest, on the generated demo object.
#include <hocp/registration/cluttered_views.h>
#include <hocp/registration/ihf.h>
#include <hocp/render/synthetic.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

using namespace hocp;

namespace {

// The quick test forest (IhfTrainingOptions::quick), trained on the object alone or also
// on cluttered views with background patches.
IhfTrainingOptions quickTraining(bool clutter)
{
  IhfTrainingOptions o = IhfTrainingOptions::quick(0.8);
  if (clutter) {
    o.occlusion = 0.6;
    o.background_patches = 30;
  }
  return o;
}

const std::shared_ptr<IhfModel>& forest(bool clutter)
{
  static std::shared_ptr<IhfModel> models[2];
  if (!models[clutter]) {
    IhfTrainingStats stats;
    models[clutter] = trainIhf(makeDemoObject(), quickTraining(clutter), {}, &stats);
    std::printf("[ forest ] %s: %zu views (%zu cluttered, %.0f%% hidden on average), %zu patches (%zu background), "
                "%.1f s views, %.1f s trees\n",
                clutter ? "with clutter" : "object alone", stats.views, stats.cluttered_views, 100 * stats.mean_hidden,
                stats.patches, stats.background_patches, stats.seconds_views, stats.seconds_trees);
  }
  return models[clutter];
}

// ADD of a pose over the demo object's vertices, as a fraction of its diameter.
double addFraction(const Mesh& object, const Pose& est, const Pose& truth)
{
  double sum = 0;
  for (const auto& v : object.vertices)
    sum += (est * v.cast<double>() - truth * v.cast<double>()).norm();
  return sum / double(object.vertices.size()) / object.diameter();
}

// The benchmark's coarse box: the full silhouette's box, 10% wider per side.
Box coarseBox(const ClutteredScene& scene)
{
  const Box b = scene.object_box;
  const int mx = b.width / 10, my = b.height / 10;
  return Box{b.x - mx, b.y - my, b.width + 2 * mx, b.height + 2 * my};
}

} // namespace

TEST(ClutteredViews, HideTheShareAskedForAndAreSeeded)
{
  const Mesh object = makeDemoObject();
  const Intrinsics K = Intrinsics::linemod();
  const MeshObjectRenderer renderer(object, K);
  ClutterSpec spec;
  spec.diameter = object.diameter();
  spec.centre = object.bounds().center().cast<double>();
  spec.floor_z = object.bounds().min().z();
  spec.max_hidden = 0.6;
  ViewSphereOptions vo = quickTraining(false).views;
  vo.centre = spec.centre;
  const auto views = sampleViewSphere(vo);
  ASSERT_GT(views.size(), 20u);
  double hidden = 0;
  int n = 0, with_clutter = 0, within = 0;
  for (std::size_t v = 0; v < views.size(); v += views.size() / 20) {
    ClutteredView view;
    ASSERT_TRUE(renderClutteredView(renderer, views[v].object_to_camera, K, spec, 100 + v, view));
    // The occluder hides at most what was asked (plus the pixels of its straight edge);
    // a solid standing beside the object may hide some more.
    EXPECT_GE(view.hidden, 0.0);
    EXPECT_LT(view.hidden, 1.0);
    within += view.hidden <= spec.max_hidden + 0.05;
    hidden += view.hidden;
    ++n;
    // The box holds the object and clutter, labelled; the object's labels lie inside its
    // silhouette rendered alone.
    DepthImage alone;
    LabelImage alone_labels;
    renderer.render(views[v].object_to_camera, alone, &alone_labels);
    std::size_t object_px = 0, clutter_px = 0;
    for (int y = view.box.y; y < view.box.y + view.box.height; ++y)
      for (int x = view.box.x; x < view.box.x + view.box.width; ++x) {
        if (view.labels(x, y) == kObject) {
          ++object_px;
          EXPECT_EQ(alone_labels(x, y), 1) << "object label outside the silhouette at " << x << "," << y;
        }
        clutter_px += view.labels(x, y) == kClutter;
      }
    EXPECT_GT(object_px, 0u);
    with_clutter += clutter_px > 0;
    // The same seed gives the same view.
    ClutteredView again;
    renderClutteredView(renderer, views[v].object_to_camera, K, spec, 100 + v, again);
    EXPECT_EQ(again.depth.data, view.depth.data);
    EXPECT_EQ(again.box.x, view.box.x);
  }
  // U(0, 0.6) hides 0.3 on average.
  EXPECT_NEAR(hidden / n, 0.3, 0.12);
  EXPECT_GE(within, n * 8 / 10) << "most views hide no more than asked";
  EXPECT_GE(with_clutter, n - 1) << "nearly every box holds clutter";
}

TEST(ClutteredViews, OtherObjectsOccludeHalfOfTheViews)
{
  const Mesh object = makeDemoObject();
  const Intrinsics K = Intrinsics::linemod();
  const MeshObjectRenderer renderer(object, K);
  std::vector<Mesh> others{makeUVSphere(0.05f), makeCylinder(0.03f, 0.12f)};
  others[0].name = "ball";
  others[1].name = "can";
  ClutterSpec spec;
  spec.diameter = object.diameter();
  spec.centre = object.bounds().center().cast<double>();
  spec.floor_z = object.bounds().min().z();
  spec.max_hidden = 0.6;
  spec.occluder_meshes = &others;
  ViewSphereOptions vo = quickTraining(false).views;
  vo.centre = spec.centre;
  const auto views = sampleViewSphere(vo);
  int by_mesh = 0, by_box = 0, n = 0;
  for (std::size_t v = 0; v < views.size(); v += 3, ++n) {
    ClutteredView view;
    ASSERT_TRUE(renderClutteredView(renderer, views[v].object_to_camera, K, spec, 500 + v, view));
    if (view.occluder == "ball" || view.occluder == "can")
      ++by_mesh;
    else if (view.occluder == "box")
      ++by_box;
  }
  std::printf("[ occluders ] %d of %d views by another object, %d by the box\n", by_mesh, n, by_box);
  // Half of the views draw another object; a few of those fall back to the box when every
  // placement hides too much.
  EXPECT_GT(by_mesh, n / 4);
  EXPECT_LT(by_mesh, 3 * n / 4);
  EXPECT_GT(by_box, n / 4);
}

TEST(ClutterTraining, BackgroundPatchesGetALowForegroundProbability)
{
  const Mesh object = makeDemoObject();
  const IhfEstimator clean(forest(false)), cluttered(forest(true));
  double object_sum = 0, clutter_sum = 0;
  std::size_t object_n = 0, clutter_n = 0;
  for (int seed = 1; seed <= 4; ++seed) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(seed);
    const auto scene = makeClutteredScene(object, so);
    const Box box = coarseBox(*scene).clipped(scene->K.width, scene->K.height);
    const IhfResult r = cluttered.estimate(scene->depth, scene->K, box);
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.foreground.width, box.width);
    for (int y = 0; y < box.height; ++y)
      for (int x = 0; x < box.width; ++x) {
        const float p = r.foreground(x, y);
        if (!std::isfinite(p))
          continue;
        EXPECT_TRUE(p >= 0.f && p <= 1.f);
        if (scene->labels(box.x + x, box.y + y) == 1) {
          object_sum += p;
          ++object_n;
        }
        else if (scene->depth(box.x + x, box.y + y) > 0) {
          clutter_sum += p;
          ++clutter_n;
        }
      }
    // A forest trained on the object alone calls everything the object.
    const IhfResult rc = clean.estimate(scene->depth, scene->K, box);
    ASSERT_TRUE(rc.ok) << rc.error;
    for (float p : rc.foreground.data)
      if (std::isfinite(p))
        EXPECT_EQ(p, 1.f);
  }
  ASSERT_GT(object_n, 100u);
  ASSERT_GT(clutter_n, 100u);
  const double object_mean = object_sum / object_n, clutter_mean = clutter_sum / clutter_n;
  std::printf("[ foreground ] object pixels %.3f (%zu), clutter pixels %.3f (%zu)\n", object_mean, object_n,
              clutter_mean, clutter_n);
  // Measured: 0.71 on the object, 0.54 on clutter (the demo object's flat faces look like
  // the table and the box solids, so the quick forest separates them only partly).
  EXPECT_GT(object_mean, clutter_mean + 0.1);
  EXPECT_GT(object_mean, 0.5);
}

TEST(ClutterTraining, RegistersOccludedObjectsTheCleanForestMisses)
{
  const Mesh object = makeDemoObject();
  const IhfEstimator clean(forest(false)), cluttered(forest(true));
  const int scenes = 12;
  int right_clean = 0, right_cluttered = 0;
  for (int seed = 1; seed <= scenes; ++seed) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(seed);
    so.occluder = true;
    so.occluder_height = 0.3; // 15-45% of the object's height hidden
    const auto scene = makeClutteredScene(object, so);
    const Box box = coarseBox(*scene);
    const IhfResult a = clean.estimate(scene->depth, scene->K, box);
    const IhfResult b = cluttered.estimate(scene->depth, scene->K, box);
    const double ea = a.ok ? addFraction(object, a.pose, scene->object_pose) : 9;
    const double eb = b.ok ? addFraction(object, b.pose, scene->object_pose) : 9;
    std::printf("[ occluded ] seed %d (%.0f%% visible): ADD %.3f diam object alone (%.0f deg, %.0f mm), "
                "%.3f with clutter (%.0f deg, %.0f mm)\n",
                seed, 100 * scene->visible_fraction, ea, hocp::test::rotationErrorDeg(a.pose, scene->object_pose),
                1e3 * (a.pose.translation() - scene->object_pose.translation()).norm(), eb,
                hocp::test::rotationErrorDeg(b.pose, scene->object_pose),
                1e3 * (b.pose.translation() - scene->object_pose.translation()).norm());
    right_clean += ea < 0.1;
    right_cluttered += eb < 0.1;
  }
  std::printf("[ occluded ] right: %d/%d object alone, %d/%d with clutter\n", right_clean, scenes, right_cluttered,
              scenes);
  // Measured: 0/12 for the object alone, 4/12 with clutter.
  EXPECT_GE(right_cluttered, right_clean + 2);
}

TEST(ClutterTraining, TheForestFileKeepsTheClutterOptionsAndProbabilities)
{
  const auto& model = forest(true);
  ASSERT_TRUE(model->forest.knowsBackground());
  const std::string path = testing::TempDir() + "/clutter.ihf";
  model->save(path);
  const auto back = IhfModel::load(path);
  EXPECT_EQ(back->options.occlusion, model->options.occlusion);
  EXPECT_EQ(back->options.background_patches, model->options.background_patches);
  EXPECT_EQ(back->options.clutter_scales, model->options.clutter_scales);
  EXPECT_EQ(back->options.forest.class_split_probability, model->options.forest.class_split_probability);
  EXPECT_TRUE(back->forest.knowsBackground());
  // The same pose and the same foreground map from the loaded file.
  const Mesh object = makeDemoObject();
  const auto scene = makeClutteredScene(object, ClutteredSceneOptions{});
  const Box box = coarseBox(*scene);
  const IhfResult a = IhfEstimator(model).estimate(scene->depth, scene->K, box);
  const IhfResult b = IhfEstimator(back).estimate(scene->depth, scene->K, box);
  ASSERT_TRUE(a.ok && b.ok);
  EXPECT_TRUE(a.pose.isApprox(b.pose, 1e-9));
  ASSERT_EQ(a.foreground.data.size(), b.foreground.data.size());
  for (std::size_t i = 0; i < a.foreground.data.size(); ++i)
    if (std::isfinite(a.foreground.data[i]))
      EXPECT_EQ(a.foreground.data[i], b.foreground.data[i]);
}

TEST(ClutterTraining, TheOccluderMeshesAreNamedInTheForestFile)
{
  IhfTrainingOptions o = IhfTrainingOptions::quick(0.8);
  o.views.level = 0; // a handful of views: only the header is looked at
  o.views.rolls_deg = {0};
  o.occlusion = 0.5;
  o.occluder_meshes = {makeUVSphere(0.05f)};
  o.occluder_meshes[0].name = "ball";
  const auto model = trainIhf(makeDemoObject(), o);
  const std::string path = testing::TempDir() + "/occluders.ihf";
  model->save(path);
  const auto back = IhfModel::load(path);
  ASSERT_EQ(back->options.occluder_meshes.size(), 1u);
  EXPECT_EQ(back->options.occluder_meshes[0].name, "ball");
  // A mesh without faces cannot occlude anything: refused by name before training.
  o.occluder_meshes = {Mesh{}};
  o.occluder_meshes[0].name = "empty";
  hocp::test::expectErrorMentioning([&] { trainIhf(makeDemoObject(), o); }, {"occluder mesh 'empty'"});
  // Occluders without cluttered views would never be drawn.
  o.occlusion = 0;
  o.background_patches = 0;
  o.occluder_meshes = {makeUVSphere(0.05f)};
  hocp::test::expectErrorMentioning([&] { o.validate(); }, {"occluder meshes"});
}

TEST(ClutterTraining, BadClutterOptionsAreRefusedByName)
{
  IhfTrainingOptions o = IhfTrainingOptions::quick(0.8);
  o.occlusion = 1.5;
  hocp::test::expectErrorMentioning([&] { o.validate(); }, {"occlusion"});
  o.occlusion = 0.5;
  o.background_patches = -1;
  hocp::test::expectErrorMentioning([&] { o.validate(); }, {"background_patches"});
  o.background_patches = 10;
  o.clutter_scales = {0.5};
  hocp::test::expectErrorMentioning([&] { o.validate(); }, {"clutter_scales"});
  o.clutter_scales = {};
  hocp::test::expectErrorMentioning([&] { o.validate(); }, {"clutter_scales"});
  o.clutter_scales = {1.0};
  o.forest.class_split_probability = 2;
  hocp::test::expectErrorMentioning([&] { o.validate(); }, {"class_split_probability"});
  IhfOptions io;
  hocp::test::expectErrorMentioning([&] { setIhfOptions(io, "foreground_mask=1.5"); }, {"foreground_mask"});
  io = IhfOptions{};
  setIhfOption(io, "foreground_mask", "0.3");
  EXPECT_EQ(io.foreground_mask, 0.3);
}
