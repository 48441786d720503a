// Benchmark dataset generation: Kinect v1 sensor model statistics with known answers, the
// table plane fit, distractor placement, and an end-to-end run on two real LM-O frames.
#include <hocp/eval/make_dataset.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/scene.h>
#include <hocp/render/sensor_model.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

using namespace hocp;
namespace fs = std::filesystem;

namespace {

const std::string kLmo = std::string(HOCP_SHARED_DATA) + "/lmo";

Pose makePose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t)
{
  Pose T = Pose::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

Pose translation(double x, double y, double z) { return makePose(Eigen::Matrix3d::Identity(), {x, y, z}); }

KinectV1Options only(bool KinectV1Options::*flag)
{
  KinectV1Options o = KinectV1Options::none();
  o.*flag = true;
  return o;
}

// Box (20 cm wide, front face at 1.0 m) before a wall at 1.5 m that covers the upper half
// of the view (y < 0), plus a floor 0.25 m below the camera from 0.5 m to 10 m (seen at
// grazing angles far away, and beyond the 4 m range) in the lower half.
struct TestScene {
  Intrinsics K = Intrinsics::linemod();
  Mesh box = makeBox({0.2f, 0.2f, 0.1f});
  Mesh wall = makePlane(3.0f, 1.5f);
  Mesh floor = makePlane(20.0f, 9.5f);
  DepthImage depth;
  static constexpr int kWallRow = 200; // image row through the box and the wall
  TestScene(bool with_floor = true)
  {
    std::vector<RenderItem> items{{&box, translation(0, 0, 1.05), 1}, {&wall, translation(0, -0.75, 1.5), 2}};
    // The floor: plane z = 0 rotated to y = 0.25 (below the camera), normal -y.
    const Pose floor_pose =
        makePose(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix(), {0, 0.25, 5.25});
    if (with_floor)
      items.push_back({&floor, floor_pose, 3});
    DepthRenderer(K).render(items, depth);
  }
};

double stddev(const std::vector<double>& v, double& mean)
{
  mean = 0;
  for (double x : v)
    mean += x;
  mean /= double(v.size());
  double s = 0;
  for (double x : v)
    s += (x - mean) * (x - mean);
  return std::sqrt(s / double(v.size() - 1));
}

} // namespace

// ---- sensor model -------------------------------------------------------------------------

TEST(SensorModel, AxialNoiseSigmaOnAFlatPlane)
{
  // Fronto-parallel plane at 1.5 m: sigma = 1.2 mm + 1.9 mm/m^2 * 1.1^2 = 3.499 mm.
  const Intrinsics K = Intrinsics::linemod();
  const DepthImage flat(K.width, K.height, 1.5f);
  const DepthImage noisy = applyKinectV1(flat, K, only(&KinectV1Options::axial_noise));
  std::vector<double> z(noisy.data.begin(), noisy.data.end());
  double mean = 0;
  const double sigma = stddev(z, mean);
  EXPECT_NEAR(sigma, 0.0012 + 0.0019 * 1.1 * 1.1, 0.02 * 0.003499); // 307200 samples: < 1%
  EXPECT_NEAR(mean, 1.5, 0.00005);
  // At 0.4 m the quadratic term vanishes.
  const DepthImage near_plane(K.width, K.height, 0.4f);
  const DepthImage n2 = applyKinectV1(near_plane, K, only(&KinectV1Options::axial_noise));
  std::vector<double> z2(n2.data.begin(), n2.data.end());
  EXPECT_NEAR(stddev(z2, mean), 0.0012, 0.02 * 0.0012);
}

TEST(SensorModel, QuantisationStepGrowsWithDepthSquared)
{
  // A dense ramp of depths; the output takes discrete values whose spacing is the step.
  const Intrinsics K = Intrinsics::linemod();
  DepthImage ramp(K.width, K.height);
  for (std::size_t i = 0; i < ramp.data.size(); ++i)
    ramp.data[i] = float(0.8 + 1.5 * double(i) / double(ramp.data.size()));
  const KinectV1Options o = only(&KinectV1Options::quantisation);
  const DepthImage q = applyKinectV1(ramp, K, o);
  std::set<float> levels(q.data.begin(), q.data.end());
  auto stepAt = [&](double z) {
    auto it = levels.lower_bound(float(z));
    const float hi = *it, lo = *std::prev(it);
    return double(hi - lo);
  };
  // Disparity quantisation: step = c z^2; the real Kinect scan gives c = 0.0029 / m
  // (2.9 mm at 1 m, 11.6 mm at 2 m; doc/dataset.md).
  EXPECT_NEAR(stepAt(1.0), 0.0029, 0.0029 * 0.02);
  EXPECT_NEAR(stepAt(2.0), 0.0116, 0.0116 * 0.02);
  EXPECT_NEAR(stepAt(2.0) / stepAt(1.0), 4.0, 0.1);
  // Rounding: no output is more than half a step from its input.
  for (std::size_t i = 0; i < q.data.size(); i += 97) {
    const double z = ramp.data[i];
    EXPECT_LE(std::abs(q.data[i] - z), 0.5 * 0.0029 * z * z * 1.02 + 1e-6);
  }
}

TEST(SensorModel, NoDepthOutsideTheWorkingRange)
{
  const Intrinsics K = Intrinsics::linemod();
  DepthImage d(K.width, K.height, 0.f);
  const float zs[] = {0.2f, 0.39f, 0.42f, 1.0f, 3.9f, 4.1f, 6.0f};
  for (int x = 0; x < K.width; ++x)
    for (int y = 0; y < K.height; ++y)
      d(x, y) = zs[(x / 40) % 7];
  KinectV1Options o; // everything on (the stripes shadow each other: no count below)
  const DepthImage all = applyKinectV1(d, K, o);
  for (float z : all.data)
    EXPECT_TRUE(z == 0.f || (z >= 0.4f && z <= 4.0f)) << z;
  o.random_dropout = o.projector_shadow = o.lateral_jitter = false; // jitter copies neighbours
  const DepthImage out = applyKinectV1(d, K, o);
  int in_range = 0, expected_in_range = 0;
  for (float z : d.data)
    expected_in_range += z > 0.41f && z < 3.95f;
  for (std::size_t i = 0; i < out.data.size(); ++i) {
    if (out.data[i] > 0) {
      EXPECT_GE(out.data[i], 0.4f);
      EXPECT_LE(out.data[i], 4.0f);
      ++in_range;
    }
    if (d.data[i] < 0.38f || d.data[i] > 4.05f) { // beyond noise + step of the limits
      EXPECT_EQ(out.data[i], 0.f);
    }
  }
  EXPECT_GT(in_range, expected_in_range * 99 / 100); // noise and steps stay in range
}

TEST(SensorModel, ProjectorShadowOnTheLeftWithTheBaselineWidth)
{
  // Projector at +x: a wall point left of the box sends its projector ray to the right,
  // through the box, so the shadow lies on the -x (left) side of the box. On the wall
  // (z_w = 1.5 m) behind the box's front edge (z_b = 1.0 m) it is
  // fx * b * (1/z_b - 1/z_w) = 572.41 * 0.075 * (1 - 1/1.5) = 14.3 px wide.
  TestScene s(false);
  const auto mask = projectorShadowMask(s.depth, s.K, 0.075);
  const int y = TestScene::kWallRow;
  int left_edge = -1, right_edge = -1;
  for (int x = 0; x < s.K.width; ++x)
    if (s.depth(x, y) < 1.2f) {
      if (left_edge < 0)
        left_edge = x;
      right_edge = x;
    }
  ASSERT_GT(left_edge, 0);
  int shadow_left = 0, shadow_right = 0, shadow_box = 0, first = s.K.width, last = -1;
  for (int x = 0; x < s.K.width; ++x) {
    if (!mask(x, y))
      continue;
    if (x < left_edge) {
      ++shadow_left;
      first = std::min(first, x);
      last = std::max(last, x);
    }
    else if (x > right_edge)
      ++shadow_right;
    else
      ++shadow_box;
  }
  // On the pixel grid the band loses up to 1 px (the box's first pixel centre lies up to
  // 1 px right of its true edge) plus the 0.25 px tolerance of the test.
  const double expected = s.K.fx * 0.075 * (1.0 / 1.0 - 1.0 / 1.5);
  EXPECT_GE(shadow_left, expected - 1.25 - 1e-9);
  EXPECT_LE(shadow_left, expected + 0.5);
  EXPECT_EQ(last, left_edge - 1); // the band touches the box
  EXPECT_EQ(shadow_right, 0);
  EXPECT_EQ(shadow_box, 0);
  // Halving the baseline halves the band; the full model removes those pixels.
  const auto half = projectorShadowMask(s.depth, s.K, 0.0375);
  int n_half = 0;
  for (int x = 0; x < s.K.width; ++x)
    n_half += half(x, y);
  EXPECT_GE(n_half, expected / 2 - 1.25 - 1e-9);
  EXPECT_LE(n_half, expected / 2 + 0.5);
  const DepthImage out = applyKinectV1(s.depth, s.K, only(&KinectV1Options::projector_shadow));
  for (int x = first; x <= last; ++x)
    EXPECT_EQ(out(x, y), 0.f);
  EXPECT_GT(out(first - 2, y), 0.f);
}

TEST(SensorModel, GrazingAnglesLoseDepth)
{
  TestScene s;
  const auto angle = viewingAngleDeg(s.depth, s.K, 0.02, 2);
  // Wall straight ahead: angle = angle of the ray to the optical axis (small); floor far
  // away: the ray runs nearly along it.
  EXPECT_LT(angle(s.K.width / 2 - 150, TestScene::kWallRow), 20.f);
  const DepthImage out = applyKinectV1(s.depth, s.K, only(&KinectV1Options::grazing_dropout));
  // The floor at 5 - 7 m seen from 0.25 m above: > 87 degrees, dropout probability
  // > (87 - 75) / (88 - 75) = 0.92; the wall (< 20 degrees) keeps everything.
  int floor_far = 0, floor_far_lost = 0, wall = 0, wall_lost = 0;
  for (int y = 0; y < s.K.height; ++y)
    for (int x = 0; x < s.K.width; ++x) {
      const float z = s.depth(x, y);
      if (z > 5.0f && z < 7.0f) {
        ++floor_far;
        floor_far_lost += out(x, y) == 0.f;
      }
      if (std::abs(z - 1.5f) < 1e-3f) {
        ++wall;
        wall_lost += out(x, y) == 0.f;
      }
    }
  ASSERT_GT(floor_far, 100);
  EXPECT_GT(floor_far_lost, floor_far * 85 / 100);
  EXPECT_LT(wall_lost, wall / 1000 + 1);
}

TEST(SensorModel, DeterministicForASeed)
{
  TestScene s;
  KinectV1Options o;
  o.seed = 42;
  const DepthImage a = applyKinectV1(s.depth, s.K, o);
  const DepthImage b = applyKinectV1(s.depth, s.K, o);
  EXPECT_EQ(a.data, b.data);
  o.seed = 43;
  const DepthImage c = applyKinectV1(s.depth, s.K, o);
  EXPECT_NE(a.data, c.data);
}

TEST(SensorModel, EverySwitchOffIsIdentityAndEachSwitchActs)
{
  TestScene s;
  EXPECT_EQ(applyKinectV1(s.depth, s.K, KinectV1Options::none()).data, s.depth.data);
  const std::pair<const char*, bool KinectV1Options::*> parts[] = {
      {"projector_shadow", &KinectV1Options::projector_shadow}, {"grazing_dropout", &KinectV1Options::grazing_dropout},
      {"lateral_jitter", &KinectV1Options::lateral_jitter},     {"axial_noise", &KinectV1Options::axial_noise},
      {"quantisation", &KinectV1Options::quantisation},         {"range_limits", &KinectV1Options::range_limits},
      {"random_dropout", &KinectV1Options::random_dropout}};
  const DepthImage full = applyKinectV1(s.depth, s.K, KinectV1Options{});
  for (const auto& [name, flag] : parts) {
    // Alone it changes the image ...
    EXPECT_NE(applyKinectV1(s.depth, s.K, only(flag)).data, s.depth.data) << name;
    // ... and switching it off from the full model changes the result.
    KinectV1Options o;
    o.*flag = false;
    EXPECT_NE(applyKinectV1(s.depth, s.K, o).data, full.data) << name;
  }
  // Parameters that make a part a no-op are identity too.
  KinectV1Options o = only(&KinectV1Options::random_dropout);
  o.dropout_probability = 0;
  EXPECT_EQ(applyKinectV1(s.depth, s.K, o).data, s.depth.data);
}

TEST(SensorModel, RejectsBadOptionsAndSizes)
{
  TestScene s;
  KinectV1Options o;
  o.min_depth = 5;
  EXPECT_THROW(applyKinectV1(s.depth, s.K, o), Error);
  Intrinsics K2 = s.K;
  K2.width = 320;
  EXPECT_THROW(applyKinectV1(s.depth, K2, KinectV1Options{}), Error);
}

// ---- table plane --------------------------------------------------------------------------

namespace {

// Objects standing on a tilted table: normal n (pointing up, towards the camera).
struct TableFixture {
  Eigen::Vector3d n = Eigen::Vector3d(0, -std::cos(0.7), -std::sin(0.7)).normalized();
  double offset = 0;
  std::vector<Mesh> meshes;
  std::vector<SceneObject> objects;
  Eigen::Matrix3d upFrame(double tilt_deg, double yaw) const
  {
    // Rotation whose z axis is n tilted by tilt_deg about a horizontal axis.
    Eigen::Vector3d x = Eigen::Vector3d::UnitX();
    x = (x - n * n.dot(x)).normalized();
    Eigen::Matrix3d F;
    F.col(0) = x;
    F.col(1) = n.cross(x);
    F.col(2) = n;
    return F * Eigen::AngleAxisd(tilt_deg * M_PI / 180, Eigen::Vector3d::UnitX()) *
           Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
  }
  // Adds a box whose lowest point is `gap` above the table.
  void add(const Eigen::Vector2d& xy, double gap, double tilt_deg, double yaw)
  {
    meshes.push_back(makeBox({0.07f, 0.05f, 0.09f}));
    const Eigen::Matrix3d R = upFrame(tilt_deg, yaw);
    Eigen::Vector3d foot = Eigen::Vector3d(xy.x(), 0.1, 0.9 + xy.y());
    foot += n * (offset - n.dot(foot));
    Pose p = makePose(R, foot);
    // Lift so that the lowest vertex is exactly gap above the plane.
    double low = 1e9;
    for (const auto& v : meshes.back().vertices)
      low = std::min(low, n.dot(p * v.cast<double>()));
    p.translation() += n * (offset + gap - low);
    objects.push_back({int(objects.size()) + 1, nullptr, p});
  }
  void finish()
  {
    for (std::size_t i = 0; i < objects.size(); ++i)
      objects[i].mesh = &meshes[i];
  }
  TableFixture()
  {
    offset = n.dot(Eigen::Vector3d(0, 0.1, 0.9));
    meshes.reserve(16);
    const double gaps[] = {0.0, 0.002, 0.004, 0.003, 0.006, 0.001};
    for (int i = 0; i < 6; ++i)
      add({-0.25 + 0.1 * i, 0.1 * (i % 3) - 0.1}, gaps[i], (i % 3) - 1.0, 0.5 * i); // axes within 1 deg
    add({0.35, 0}, -0.02, 14, 0.3); // leaning cat: 14 degrees, 2 cm into the table
    add({-0.35, 0}, 0.03, 0, 1.0);  // standing on something 3 cm high
    finish();
  }
};

} // namespace

TEST(TablePlane, RobustToALeaningObjectAndOneOnAStand)
{
  TableFixture f;
  const TablePlane p = fitTablePlane(f.objects);
  EXPECT_LT(std::acos(std::min(1.0, p.normal.dot(f.n))) * 180 / M_PI, 1.0);
  // Through the lowest inlier (gap 0), not through the leaning object's corner 2 cm lower.
  EXPECT_NEAR(p.offset, f.offset, 0.002);
  EXPECT_FALSE(p.axis_inlier[6]);
  EXPECT_FALSE(p.height_inlier[6]);
  EXPECT_FALSE(p.height_inlier[7]);
  for (int i = 0; i < 6; ++i) {
    EXPECT_TRUE(p.axis_inlier[std::size_t(i)]) << i;
    EXPECT_TRUE(p.height_inlier[std::size_t(i)]) << i;
    EXPECT_GE(p.gaps[std::size_t(i)], -0.002) << i;
  }
  EXPECT_NEAR(p.gaps[6], -0.02, 0.003);
  // Median option: through the median lowest point of the inliers (gap ~2.5 mm).
  TableFitOptions med;
  med.height_quantile = 0.5;
  EXPECT_NEAR(fitTablePlane(f.objects, med).offset, f.offset + 0.0025, 0.002);
  // The table mesh lies in the plane.
  const Mesh table = makeTableMesh(p, 2.0);
  for (const auto& v : table.vertices)
    EXPECT_NEAR(p.height(v.cast<double>()), 0.0, 1e-5);
}

TEST(Distractors, StandOnTheTableAndNeverIntersectObjects)
{
  TableFixture f;
  const TablePlane p = fitTablePlane(f.objects);
  const Intrinsics K = Intrinsics::linemod();
  int placed = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    DistractorOptions o;
    o.count = 10;
    o.seed = seed;
    const auto ds = placeDistractors(f.objects, p, K, o);
    placed += int(ds.size());
    for (std::size_t a = 0; a < ds.size(); ++a) {
      const Distractor& d = ds[a];
      double low = 1e9;
      for (const auto& v : d.mesh.vertices)
        low = std::min(low, p.height(v.cast<double>()));
      EXPECT_NEAR(low, 0.0, 0.001);
      // No object vertex inside the solid, no distractor vertex inside an object's box.
      for (const auto& obj : f.objects) {
        for (const auto& v : obj.mesh->vertices)
          EXPECT_FALSE(distractorContains(d, obj.pose * v.cast<double>()));
        const Eigen::AlignedBox3f b = obj.mesh->bounds();
        for (const auto& v : d.mesh.vertices)
          EXPECT_FALSE(b.contains((obj.pose.inverse() * v.cast<double>()).cast<float>()));
      }
      for (std::size_t b = 0; b < a; ++b)
        for (const auto& v : ds[b].mesh.vertices)
          EXPECT_FALSE(distractorContains(d, v.cast<double>()));
    }
    // Same seed, same layout.
    const auto again = placeDistractors(f.objects, p, K, o);
    ASSERT_EQ(again.size(), ds.size());
    for (std::size_t a = 0; a < ds.size(); ++a)
      EXPECT_TRUE(again[a].pose.isApprox(ds[a].pose));
  }
  EXPECT_GT(placed, 20 * 10 / 2);
  DistractorOptions none;
  none.count = 0;
  EXPECT_TRUE(placeDistractors(f.objects, p, K, none).empty());
}

// ---- end to end on real LM-O frames -------------------------------------------------------

TEST(MakeDataset, TwoRealFramesMatchBopBoxes)
{
  ASSERT_TRUE(fs::exists(kLmo + "/test/000002/scene_gt.json"))
      << "no LM-O data at " << kLmo << " (the shared data folder; see HOCP_SHARED_DATA)";
  const fs::path out = fs::path(testing::TempDir()) / "hocp_test_dataset";
  fs::remove_all(out);
  dataset::MakeDatasetOptions o;
  o.src = kLmo;
  o.out = out.string();
  o.frames = {3, 17};
  o.seed = 7;
  int calls = 0;
  const auto sum = dataset::makeDataset(o, [&](int, int total, double) {
    EXPECT_EQ(total, 2);
    ++calls;
  });
  EXPECT_EQ(calls, 2);
  EXPECT_EQ(sum.frames, 2);

  const bop::Scene ours = bop::readScene((out / "test/000002").string());
  const bop::Scene ref = bop::readScene(kLmo + "/test/000002");
  ASSERT_EQ(ours.frames.size(), 2u);
  int n = 0, bbox_equal = 0, within_1px = 0;
  for (const auto& [im_id, f] : ours.frames) {
    const bop::Frame& r = ref.frames.at(im_id);
    ASSERT_EQ(f.gt.size(), r.gt.size());
    ASSERT_EQ(f.info.size(), r.info.size());
    const DepthImage depth = bop::readDepthPng(bop::depthPath(ours, im_id), 1.0, 640, 480);
    int valid = 0;
    for (float z : depth.data)
      valid += z > 0;
    EXPECT_GT(valid, 640 * 480 / 2); // table + objects fill most of the view
    for (std::size_t i = 0; i < f.gt.size(); ++i) {
      ++n;
      EXPECT_EQ(f.gt[i].obj_id, r.gt[i].obj_id);
      const Box a = f.info[i].bbox_obj, b = r.info[i].bbox_obj;
      bbox_equal += a.x == b.x && a.y == b.y && a.width == b.width && a.height == b.height;
      within_1px += std::abs(a.x - b.x) <= 1 && std::abs(a.y - b.y) <= 1 &&
                    std::abs(a.x + a.width - b.x - b.width) <= 1 && std::abs(a.y + a.height - b.y - b.height) <= 1;
      EXPECT_NEAR(f.info[i].px_count_all, r.info[i].px_count_all, 0.01 * r.info[i].px_count_all);
      EXPECT_LE(f.info[i].px_count_visib, f.info[i].px_count_all);
      EXPECT_LE(f.info[i].px_count_valid, f.info[i].px_count_all);
    }
  }
  EXPECT_EQ(n, 16);
  EXPECT_GE(bbox_equal, n - 2);
  EXPECT_EQ(within_1px, n);
  EXPECT_TRUE(fs::exists(out / "test/000002/mask/000003_000000.png"));
  EXPECT_TRUE(fs::exists(out / "test/000002/mask_visib/000017_000007.png"));
  EXPECT_TRUE(fs::exists(out / "models/models_info.json"));
  EXPECT_TRUE(fs::exists(out / "models_eval/obj_000001.ply"));
  const auto cfg = dataset::readDatasetConfig((out / "dataset_config.json").string());
  EXPECT_EQ(cfg.seed, 7u);
  EXPECT_EQ(cfg.frames, o.frames);
  EXPECT_EQ(cfg.scene.distractors.count, o.scene.distractors.count);
  EXPECT_DOUBLE_EQ(cfg.kinect.quantisation_coefficient, o.kinect.quantisation_coefficient);

  // A non-empty output is refused unless overwrite is set.
  EXPECT_THROW(dataset::makeDataset(o), Error);
  o.overwrite = true;
  o.frames = {8};
  EXPECT_NO_THROW(dataset::makeDataset(o));
  EXPECT_EQ(bop::readScene((out / "test/000002").string()).frames.size(), 1u);
  // Bad input is named.
  o.frames = {4};
  EXPECT_THROW(dataset::makeDataset(o), Error);
  fs::remove_all(out);
}

TEST(MakeDataset, SameSeedSameFilesWhateverTheThreadCount)
{
  ASSERT_TRUE(fs::exists(kLmo + "/test/000002/scene_gt.json"))
      << "no LM-O data at " << kLmo << " (the shared data folder; see HOCP_SHARED_DATA)";
  auto slurp = [](const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  std::vector<fs::path> outs;
  for (int threads : {1, 3}) {
    const fs::path out = fs::path(testing::TempDir()) / ("hocp_test_dataset_threads" + std::to_string(threads));
    fs::remove_all(out);
    dataset::MakeDatasetOptions o;
    o.src = kLmo;
    o.out = out.string();
    o.frames = {3, 8, 17};
    o.seed = 11;
    o.threads = threads;
    dataset::makeDataset(o);
    outs.push_back(out);
  }
  // Every frame's noise and distractors come from the seed and the frame, not the thread.
  for (const char* f : {"test/000002/depth/000003.png", "test/000002/depth/000008.png", "test/000002/depth/000017.png",
                        "test/000002/scene_gt.json", "test/000002/scene_gt_info.json"}) {
    const std::string a = slurp(outs[0] / f);
    EXPECT_FALSE(a.empty()) << f;
    EXPECT_TRUE(a == slurp(outs[1] / f)) << f << " differs between 1 and 3 threads";
  }
  for (const auto& out : outs)
    fs::remove_all(out);
}

TEST(MakeDataset, AFailedRunKeepsTheOldDatasetAndLeavesNoPartialScene)
{
  ASSERT_TRUE(fs::exists(kLmo + "/test/000002/scene_gt.json"))
      << "no LM-O data at " << kLmo << " (the shared data folder; see HOCP_SHARED_DATA)";
  auto slurp = [](const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  const fs::path out = fs::path(testing::TempDir()) / "hocp_test_dataset_failed";
  fs::remove_all(out);
  dataset::MakeDatasetOptions o;
  o.src = kLmo;
  o.out = out.string();
  o.frames = {3};
  o.sensor = false;
  o.scene.distractors.count = 0;
  o.threads = 1;
  dataset::makeDataset(o);
  const fs::path scene = out / "test/000002";
  const std::vector<fs::path> old_files{scene / "scene_gt.json", scene / "scene_gt_info.json",
                                        scene / "depth/000003.png", out / "dataset_config.json"};
  std::vector<std::string> old_bytes;
  for (const auto& f : old_files)
    old_bytes.push_back(slurp(f));
  ASSERT_FALSE(old_bytes[2].empty());

  // A run that fails after its first frame (the progress callback throws): the old scene is
  // as it was, nothing of the new one is under a real name, no staging folder is left.
  o.overwrite = true;
  o.frames = {3, 8};
  o.seed = 5;
  auto fail_after_one = [](int done, int, double) {
    if (done == 1)
      throw Error("stopped on purpose");
  };
  EXPECT_THROW(dataset::makeDataset(o, fail_after_one), Error);
  for (std::size_t i = 0; i < old_files.size(); ++i)
    EXPECT_TRUE(slurp(old_files[i]) == old_bytes[i]) << old_files[i] << " changed by a failed run";
  EXPECT_FALSE(fs::exists(scene / "depth/000008.png"));
  EXPECT_FALSE(fs::exists(out / ".hocp_make_dataset.partial"));
  EXPECT_EQ(bop::readScene(scene.string()).frames.size(), 1u);

  // Into a folder that did not exist: a failure leaves no folder.
  const fs::path fresh = fs::path(testing::TempDir()) / "hocp_test_dataset_failed_fresh";
  fs::remove_all(fresh);
  dataset::MakeDatasetOptions f = o;
  f.out = fresh.string();
  f.overwrite = false;
  EXPECT_THROW(dataset::makeDataset(f, fail_after_one), Error);
  EXPECT_FALSE(fs::exists(fresh));

  // A run that succeeds replaces the scene as a whole: frame 3 of the old one is gone.
  o.frames = {8};
  dataset::makeDataset(o);
  EXPECT_FALSE(fs::exists(scene / "depth/000003.png"));
  EXPECT_TRUE(fs::exists(scene / "depth/000008.png"));
  EXPECT_EQ(bop::readScene(scene.string()).frames.count(8), 1u);
  EXPECT_FALSE(fs::exists(out / ".hocp_make_dataset.partial"));
  EXPECT_FALSE(slurp(out / "dataset_config.json") == old_bytes[3]);
  fs::remove_all(out);
}

TEST(MakeDataset, RenderedVisibilityAgainstTheRealFrames)
{
  ASSERT_TRUE(fs::exists(kLmo + "/test/000002/scene_gt.json"))
      << "no LM-O data at " << kLmo << " (the shared data folder; see HOCP_SHARED_DATA)";
  const bop::Scene ref = bop::readScene(kLmo + "/test/000002");
  std::vector<int> ids;
  for (const auto& g : ref.frames.at(3).gt)
    ids.push_back(g.obj_id);
  const auto meshes = dataset::loadModels(kLmo + "/models", ids);
  dataset::MakeDatasetOptions o;
  o.sensor = false;
  o.scene.distractors.count = 6;
  for (int im : {3, 8}) {
    const bop::Frame& f = ref.frames.at(im);
    const auto r = dataset::renderBopFrame(f, ref.scene_id, meshes, o);
    // The table sits under the objects: the median gap of the height inliers is a few mm.
    std::vector<double> gaps;
    for (std::size_t i = 0; i < r.scene.table.gaps.size(); ++i)
      if (r.scene.table.height_inlier[i])
        gaps.push_back(r.scene.table.gaps[i]);
    ASSERT_GE(gaps.size(), f.gt.size() / 2);
    std::sort(gaps.begin(), gaps.end());
    EXPECT_GE(gaps.front(), -1e-9);
    EXPECT_LT(gaps[gaps.size() / 2], 0.012);
    // Distractors never touch an annotated object.
    for (const auto& d : r.scene.distractors)
      for (const auto& obj : r.scene.objects)
        for (std::size_t v = 0; v < obj.mesh->vertices.size(); v += 7)
          EXPECT_FALSE(distractorContains(d, obj.pose * obj.mesh->vertices[v].cast<double>()));
    // Rendered visibility is at least the real one minus 0.1 for nearly every instance (the
    // real table holds extra, unannotated clutter).
    int ok = 0;
    for (std::size_t i = 0; i < f.gt.size(); ++i)
      ok += r.render.instances[i].visib_fract >= f.info[i].visib_fract - 0.1;
    EXPECT_GE(ok, int(f.gt.size()) - 1);
  }
}

TEST(Scene, TableNeverHidesASunkenObjectPart)
{
  // The TableFixture's leaning box sinks 2 cm into the table: with the cut-out it stays
  // fully visible (nothing else is in front of it); without, the table hides its corner.
  TableFixture f;
  const Intrinsics K = Intrinsics::linemod();
  SceneOptions o;
  o.distractors.count = 0;
  const std::vector<SceneObject> lean{f.objects[6]};
  SceneOptions fit_all = o;
  ComposedScene with = composeScene(f.objects, K, fit_all);
  with.objects = lean; // keep the plane fitted from all, render only the leaning box
  const RenderedFrame a = renderFrame(with, K, nullptr);
  ASSERT_GT(a.instances[0].px_count_all, 500);
  EXPECT_EQ(a.instances[0].px_count_visib, a.instances[0].px_count_all);
  with.table_cutout_depth = 0;
  const RenderedFrame b = renderFrame(with, K, nullptr);
  EXPECT_LT(b.instances[0].px_count_visib, b.instances[0].px_count_all);
  // The table itself is unchanged away from the object.
  int differ = 0;
  for (std::size_t i = 0; i < a.clean.data.size(); ++i)
    differ += a.clean.data[i] != b.clean.data[i];
  EXPECT_LE(differ, a.instances[0].px_count_all);
}
