// Point-cloud models: the cloud renderer against the mesh renderer on a dense sample of a
// known mesh, a forest trained from the cloud registering the object in generated scenes,
// the .ihf round trip of such a forest, and the errors for bad clouds.
#include <hocp/registration/ihf.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/synthetic.h>
#include <hocp/render/view_sphere.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <unistd.h>

using namespace hocp;
using hocp::test::errorOf;

namespace {

// An even, dense sample of the surface (both sides of the object), made the way a model
// cloud usually is: many area-uniform random points, then the centroid of each `voxel`
// cell (as pcl::VoxelGrid does).
std::vector<Eigen::Vector3f> sampleSurface(const Mesh& mesh, double voxel)
{
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(0, 1);
  std::map<std::array<long, 3>, std::pair<Eigen::Vector3d, int>> cells;
  const double per_area = 12.0 / (voxel * voxel); // ~12 random points per cell of the surface
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>(), b = mesh.vertices[t[1]].cast<double>(),
                          c = mesh.vertices[t[2]].cast<double>();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const int n = int(std::ceil(area * per_area));
    for (int k = 0; k < n; ++k) {
      double u = uni(rng), v = uni(rng);
      if (u + v > 1) {
        u = 1 - u;
        v = 1 - v;
      }
      const Eigen::Vector3d p = a + u * (b - a) + v * (c - a);
      const std::array<long, 3> key{long(std::floor(p.x() / voxel)), long(std::floor(p.y() / voxel)),
                                    long(std::floor(p.z() / voxel))};
      auto& cell = cells[key];
      cell.first += p;
      ++cell.second;
    }
  }
  std::vector<Eigen::Vector3f> pts;
  for (const auto& kv : cells)
    pts.push_back((kv.second.first / kv.second.second).cast<float>());
  return pts;
}

const PointCloudModel& demoCloud()
{
  static const PointCloudModel cloud = makePointCloudModel(sampleSurface(makeDemoObject(), 0.002), "demo-cloud");
  return cloud;
}

double meanDistance(const std::vector<Eigen::Vector3f>& pts, const Pose& a, const Pose& b)
{
  double sum = 0;
  for (const auto& p : pts)
    sum += (a * p.cast<double>() - b * p.cast<double>()).norm();
  return sum / double(pts.size());
}

// One cloud forest for the suite (training is the slow part).
const std::shared_ptr<IhfModel>& cloudForest()
{
  static std::shared_ptr<IhfModel> model = [] {
    IhfTrainingStats stats;
    auto m = trainIhf(demoCloud(), IhfTrainingOptions::quick(0.8), {}, &stats);
    std::printf("[ forest ] cloud of %zu points: %zu views, %zu patches, %.1f s views, %.1f s trees\n",
                demoCloud().points.size(), stats.views, stats.patches, stats.seconds_views, stats.seconds_trees);
    return m;
  }();
  return model;
}

Box withMargin(const Box& b)
{
  const int mx = b.width / 10, my = b.height / 10; // the benchmark's 10% margin
  return Box{b.x - mx, b.y - my, b.width + 2 * mx, b.height + 2 * my};
}

std::string tempPath(const std::string& name)
{
  return (std::filesystem::temp_directory_path() / ("hocp_test_cloud_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

} // namespace

TEST(CloudRenderer, MatchesTheMeshRendererOnADenseSampleOfTheMesh)
{
  const Mesh mesh = makeDemoObject();
  const PointCloudModel& cloud = demoCloud();
  ASSERT_GT(cloud.spacing, 0.0005);
  ASSERT_LT(cloud.spacing, 0.0025);
  const Intrinsics K = Intrinsics::linemod();
  const MeshObjectRenderer by_mesh(mesh, K);
  const CloudRenderer by_cloud(cloud, K);
  const ObjectRenderer* renderers[2] = {&by_mesh, &by_cloud}; // one interface for both
  // Far and near: at 0.4 m the points are ~3 px apart, so the gaps must be filled.
  const std::vector<Eigen::Vector3d> dirs = {{0.3, -0.8, 0.5}, {-0.6, 0.2, 0.7}, {0.1, 0.9, 0.4}, {0.7, 0.6, -0.2}};
  for (double distance : {0.8, 0.4})
    for (std::size_t d = 0; d < dirs.size(); ++d) {
      const Pose T = lookAtPose(dirs[d].normalized(), distance, 20.0 * double(d));
      DepthImage depth[2];
      LabelImage labels[2];
      for (int r = 0; r < 2; ++r)
        renderers[r]->render(T, depth[r], &labels[r]);
      // Common pixels; "facing" ones are those where the mesh's depth changes by less than
      // 1.5 mm per pixel per 0.4 m of distance (a pixel is 0.7 mm wide at 0.4 m: surfaces within
      // ~65 degrees of facing the camera); steeper ones are seen at grazing angles.
      const double steep = 0.0015 * distance / 0.4;
      std::size_t both = 0, either = 0, mesh_px = 0, within5 = 0, facing = 0, facing3 = 0;
      for (int y = 0; y < K.height; ++y)
        for (int x = 0; x < K.width; ++x) {
          const std::size_t i = std::size_t(y) * K.width + x;
          const bool m = labels[0].data[i] != 0, c = labels[1].data[i] != 0;
          ASSERT_EQ(c, depth[1].data[i] > 0);
          mesh_px += m;
          either += m || c;
          both += m && c;
          if (!(m && c))
            continue;
          const float err = std::abs(depth[0].data[i] - depth[1].data[i]);
          within5 += err < 0.005f;
          bool is_facing = x > 0 && y > 0 && x + 1 < K.width && y + 1 < K.height;
          for (int k = 0; k < 4 && is_facing; ++k) {
            const float nb = depth[0](x + (k == 0) - (k == 1), y + (k == 2) - (k == 3));
            is_facing = nb > 0 && std::abs(nb - depth[0].data[i]) < steep;
          }
          facing += is_facing;
          facing3 += is_facing && err < 0.003f;
        }
      ASSERT_GT(mesh_px, 500u);
      const double iou = double(both) / double(either), agree5 = double(within5) / double(both),
                   agree3 = double(facing3) / double(facing);
      std::printf("[ render ] %.1f m, view %zu: %zu mesh pixels (%.1f%% covered), IoU %.3f, %.1f%% of common pixels "
                  "within 5 mm, %.1f%% of facing ones within 3 mm\n",
                  distance, d, mesh_px, 100.0 * double(both) / double(mesh_px), iou, 100 * agree5, 100 * agree3);
      EXPECT_GT(iou, 0.8) << "distance " << distance << ", view " << d;
      EXPECT_GT(agree5, 0.85) << "distance " << distance << ", view " << d;
      EXPECT_GT(agree3, 0.95) << "distance " << distance << ", view " << d;
      EXPECT_GT(double(facing) / double(both), 0.5);
      EXPECT_GT(double(both) / double(mesh_px), 0.97) << "holes left at distance " << distance;
      // Same pixel convention: the boxes differ by at most the splat radius (+1 px).
      const Box bm = labelBox(labels[0], 1), bc = labelBox(labels[1], 1);
      const int slack = int(std::ceil(CloudRenderer::kSplatRadius * cloud.spacing * K.fx / (distance - 0.1))) + 1;
      EXPECT_LE(std::abs(bm.x - bc.x), slack);
      EXPECT_LE(std::abs(bm.y - bc.y), slack);
      EXPECT_LE(std::abs(bm.x + bm.width - bc.x - bc.width), slack);
      EXPECT_LE(std::abs(bm.y + bm.height - bc.y - bc.height), slack);
    }
}

TEST(CloudRenderer, PlaneFacingTheCameraHasItsDepthAndItsProjectedSize)
{
  // A 10 cm square on a 1 mm grid, 0.5 m in front of the camera, centred on the axis.
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i <= 100; ++i)
    for (int j = 0; j <= 100; ++j)
      pts.emplace_back(-0.05f + 0.001f * i, -0.05f + 0.001f * j, 0.f);
  const PointCloudModel plane = makePointCloudModel(pts, "plane");
  EXPECT_NEAR(plane.spacing, 0.001, 1e-6);
  Intrinsics K = Intrinsics::linemod();
  K.cx = 320;
  K.cy = 240;
  K.pixel_center = 0.5;
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(0, 0, 0.5);
  DepthImage depth;
  LabelImage labels;
  CloudRenderer(plane, K).render(T, depth, &labels);
  for (float z : depth.data)
    if (z > 0)
      ASSERT_NEAR(z, 0.5f, 2e-4f); // a range image stores range: z is exact on the pixel's ray only
  // Half-width 0.05 m -> fx * 0.1 = 57.2 px each side of the centre (320), plus the splat.
  const Box b = labelBox(labels, 1);
  const double half = K.fx * 0.05 / 0.5, splat = CloudRenderer::kSplatRadius * 0.001 * K.fx / 0.5;
  EXPECT_NEAR(b.x, 320 - half - splat, 1.5);
  EXPECT_NEAR(b.x + b.width, 320 + half + splat, 1.5);
  EXPECT_NEAR(b.y, 240 - half - splat, 1.5);
  EXPECT_NEAR(b.y + b.height, 240 + half + splat, 1.5);
  // Behind the camera or off to the side: nothing.
  T.translation() = Eigen::Vector3d(0, 0, -0.5);
  CloudRenderer(plane, K).render(T, depth, &labels);
  EXPECT_EQ(labelBox(labels, 1).width, 0);
  T.translation() = Eigen::Vector3d(3, 0, 0.5);
  CloudRenderer(plane, K).render(T, depth, &labels);
  EXPECT_EQ(labelBox(labels, 1).width, 0);
}

TEST(CloudRenderer, RealScanRenderedAtItsKnownPoseCoversItsPixelsInTheKinectFrame)
{
  // ../shared/data/pcl_milk (SOURCE.md): the carton scan in its own frame with its known
  // pose in the scene, and milk.pcd, the carton's own pixels cut out of that scene.
  const std::string dir = std::string(HOCP_SHARED_DATA) + "/pcl_milk/";
  ASSERT_TRUE(std::filesystem::exists(dir + "milk_model_frame.pcd")) << dir << " is missing";
  const PointCloudModel model = loadPointCloudModel(dir + "milk_model_frame.pcd", LengthUnit::Metres);
  const PointCloudModel crop = loadPointCloudModel(dir + "milk.pcd", LengthUnit::Metres);
  Intrinsics K; // the Kinect's, in PCL's pixel convention
  K.fx = K.fy = 525;
  K.cx = 319.5;
  K.cy = 239.5;
  K.width = 640;
  K.height = 480;
  K.pixel_center = 0;
  Pose T = Pose::Identity();
  T.linear() << 0.9688794141, -0.1197122098, 0.2166602590, -0.1168268333, -0.9928086356, -0.0261247812, 0.2182296314,
      0.0000000307, -0.9758974475;
  T.translation() << -0.1589655619, -0.2124980821, 0.0421253694;
  DepthImage rendered, scan(K.width, K.height, 0.f);
  LabelImage labels;
  CloudRenderer(model, K).render(T, rendered, &labels);
  for (const auto& p : crop.points) { // camera-frame points onto their pixels
    const Eigen::Vector2d uv = K.project(p.cast<double>());
    const int x = int(std::lround(uv.x())), y = int(std::lround(uv.y()));
    if (scan.inside(x, y))
      scan(x, y) = p.z();
  }
  std::size_t both = 0, either = 0, close = 0;
  for (std::size_t i = 0; i < scan.data.size(); ++i) {
    const bool a = scan.data[i] > 0, b = rendered.data[i] > 0;
    either += a || b;
    both += a && b;
    close += a && b && std::abs(scan.data[i] - rendered.data[i]) < 0.003f;
  }
  const double iou = double(both) / double(either), agree = double(close) / double(both);
  std::printf("[ milk   ] IoU %.3f with the scan's own pixels, %.1f%% of common pixels within 3 mm\n", iou,
              100 * agree);
  // The two files are not the same subset of the scene (12575 and 13704 points).
  EXPECT_GT(iou, 0.8);
  EXPECT_GT(agree, 0.95);
}

TEST(CloudModel, ForestTrainedFromTheCloudRegistersTheObjectAmongClutter)
{
  const auto& model = cloudForest();
  ASSERT_TRUE(model->fromCloud());
  EXPECT_TRUE(model->mesh.triangles.empty());
  const Mesh object = makeDemoObject();
  const double diameter = object.diameter();
  EXPECT_NEAR(model->info.diameter, diameter, 0.004); // voxel centroids: up to a 2 mm voxel in at each end
  const IhfEstimator est(model);
  int correct = 0;
  const int n = 4;
  for (int s = 1; s <= n; ++s) {
    ClutteredSceneOptions so;
    so.seed = std::uint64_t(s);
    so.occluder = false; // the object in full view on the table, among distractors
    const auto scene = makeClutteredScene(object, so);
    const IhfResult r = est.estimate(scene->depth, scene->K, withMargin(scene->object_box));
    ASSERT_TRUE(r.ok) << r.error;
    const double add = meanDistance(object.vertices, scene->object_pose, r.pose);
    std::printf("[ scene  ] seed %d: ADD %.1f mm (%.3f of the diameter)\n", s, add * 1e3, add / diameter);
    correct += add < 0.1 * diameter;
  }
  EXPECT_GE(correct, n - 1);
}

TEST(CloudModel, SaveLoadRoundTripGivesIdenticalPoses)
{
  auto trained = cloudForest();
  IhfModel cone_model = *trained; // the cone travels in the header too
  cone_model.options.view_cone_axis = Eigen::Vector3d(0.2, -0.3, 0.9);
  cone_model.options.view_cone_deg = 40;
  const std::string path = tempPath("roundtrip.ihf");
  cone_model.save(path);
  const auto loaded = IhfModel::load(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(loaded->fromCloud());
  EXPECT_TRUE(loaded->mesh.triangles.empty());
  ASSERT_EQ(loaded->cloud.points.size(), trained->cloud.points.size());
  for (std::size_t i = 0; i < loaded->cloud.points.size(); ++i)
    ASSERT_EQ(loaded->cloud.points[i], trained->cloud.points[i]);
  EXPECT_EQ(loaded->cloud.spacing, trained->cloud.spacing);
  EXPECT_EQ(loaded->options.view_cone_deg, 40);
  EXPECT_EQ(loaded->options.view_cone_axis, cone_model.options.view_cone_axis);

  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = 3;
  const auto scene = makeClutteredScene(object, so);
  const Box box = withMargin(scene->object_box);
  const IhfResult a = IhfEstimator(trained).estimate(scene->depth, scene->K, box);
  const IhfResult b = IhfEstimator(loaded).estimate(scene->depth, scene->K, box);
  ASSERT_TRUE(a.ok && b.ok) << a.error << b.error;
  ASSERT_EQ(a.iterations.size(), b.iterations.size());
  for (std::size_t k = 0; k < a.iterations.size(); ++k)
    EXPECT_TRUE(a.iterations[k].pose.matrix() == b.iterations[k].pose.matrix()) << "iteration " << k;
  EXPECT_EQ(a.kept.data, b.kept.data);
}

TEST(CloudModel, BadCloudsGiveClearErrors)
{
  const std::vector<Eigen::Vector3f>& good = demoCloud().points;
  // Too few points.
  const std::vector<Eigen::Vector3f> few(good.begin(), good.begin() + 50);
  EXPECT_NE(errorOf([&] { makePointCloudModel(few, "few"); }).find("at least 100"), std::string::npos);
  // All NaN.
  const std::vector<Eigen::Vector3f> nan(500, Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
  EXPECT_NE(errorOf([&] { makePointCloudModel(nan, "nan"); }).find("no finite point"), std::string::npos);
  // All points in one place: no spacing.
  const std::vector<Eigen::Vector3f> same(500, Eigen::Vector3f(0.1f, 0.2f, 0.3f));
  EXPECT_NE(errorOf([&] { makePointCloudModel(same, "same"); }).find("spacing"), std::string::npos);
  // Millimetres where metres are expected.
  const PointCloudModel mm = makePointCloudModel(good, "in-mm", 1000.0);
  const std::string e_mm = errorOf([&] { trainIhf(mm, IhfTrainingOptions::quick(0.8)); });
  EXPECT_NE(e_mm.find("probably in millimetres"), std::string::npos) << e_mm;
  EXPECT_NE(e_mm.find("in-mm"), std::string::npos) << e_mm;
  // ... and metres read as millimetres.
  const PointCloudModel tiny = makePointCloudModel(good, "tiny", 0.001);
  const std::string e_tiny = errorOf([&] { trainIhf(tiny, IhfTrainingOptions::quick(0.8)); });
  EXPECT_NE(e_tiny.find("probably in metres"), std::string::npos) << e_tiny;
  EXPECT_NE(e_tiny.find("tiny"), std::string::npos) << e_tiny;
  // A hand-made model that skipped makePointCloudModel.
  PointCloudModel raw;
  raw.name = "raw";
  raw.points = good;
  raw.points[7].x() = std::numeric_limits<float>::quiet_NaN();
  raw.spacing = 0.002;
  EXPECT_NE(errorOf([&] { trainIhf(raw, IhfTrainingOptions::quick(0.8)); }).find("non-finite"), std::string::npos);
  raw.points = good;
  raw.spacing = 10; // wider than the object (e.g. a damaged file)
  EXPECT_NE(errorOf([&] { CloudRenderer(raw, Intrinsics::linemod()); }).find("exceeds"), std::string::npos);
  // A view cone that no view of the sphere falls in (quick() starts 10 degrees above the
  // horizon; the cone points straight down).
  IhfTrainingOptions o = IhfTrainingOptions::quick(0.8);
  o.view_cone_axis = Eigen::Vector3d(0, 0, -1);
  o.view_cone_deg = 20;
  EXPECT_NE(errorOf([&] { trainIhf(demoCloud(), o); }).find("view cone"), std::string::npos);
  o.view_cone_deg = 0;
  EXPECT_NE(errorOf([&] { trainIhf(demoCloud(), o); }).find("half-angle"), std::string::npos);
}

TEST(CloudModel, LoadsPcdAndPlyFilesWithUnits)
{
  // ASCII files written here: 12 x 12 points on a 15 mm grid (a 165 mm square), in mm.
  const std::string pcd = tempPath("grid.pcd"), ply = tempPath("grid.ply"), txt = tempPath("grid.txt");
  {
    std::ofstream f(pcd);
    f << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 144\nHEIGHT 1\n"
         "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 144\nDATA ascii\n";
    for (int i = 0; i < 12; ++i)
      for (int j = 0; j < 12; ++j)
        f << 15 * i << " " << 15 * j << " 100\n";
  }
  {
    std::ofstream f(ply);
    f << "ply\nformat ascii 1.0\nelement vertex 144\nproperty float x\nproperty float y\nproperty float z\n"
         "end_header\n";
    for (int i = 0; i < 12; ++i)
      for (int j = 0; j < 12; ++j)
        f << 15 * i << " " << 15 * j << " 100\n";
  }
  std::ofstream(txt) << "1 2 3\n";
  for (const std::string& path : {pcd, ply}) {
    const PointCloudModel a = loadPointCloudModel(path, LengthUnit::Auto); // 233 units across: mm
    ASSERT_EQ(a.points.size(), 144u) << path;
    EXPECT_NEAR(a.spacing, 0.015, 1e-6) << path;
    EXPECT_NEAR(a.diameter(), 0.165 * std::sqrt(2.0), 1e-5) << path;
    const PointCloudModel m = loadPointCloudModel(path, LengthUnit::Metres);
    EXPECT_NEAR(m.spacing, 15, 1e-3) << path;
    EXPECT_NE(errorOf([&] { trainIhf(m, IhfTrainingOptions::quick(0.8)); }).find("metres"), std::string::npos);
  }
  EXPECT_NE(errorOf([&] { loadPointCloudModel(txt); }).find(".pcd or .ply"), std::string::npos);
  EXPECT_NE(errorOf([&] { loadPointCloudModel(tempPath("missing.pcd")); }).find("cannot open"), std::string::npos);
  for (const auto& p : {pcd, ply, txt})
    std::filesystem::remove(p);
}
