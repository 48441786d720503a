// The apps run as a user runs them: hocp_compare, hocp_register --overlay-each,
// hocp_recover, hocp_train and hocp_bench --overlays on data this program generates
// (`test_apps --make-data DIR`, the ctest fixture apps_data): a generated object standing
// unoccluded on a table, its depth PNG, camera.json, mesh PLY (mm) and ground truth, the
// scene as organized PCDs, a tiny forest and a two-frame BOP dataset; and bad inputs of
// each kind (scenes, cameras, models, forests), which every app's refusal table runs. The
// real Kinect scene of ../shared/data/pcl_milk checks the PCD path with a point-cloud model.
#include "app_test_util.h"
#include "overlay.h"

#include <hocp/eval/bop.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/targets.h>
#include <hocp/registration/ihf.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace hocp;

namespace {

const fs::path kData = HOCP_APPS_TEST_DATA;
const std::string kCompare = HOCP_COMPARE_EXE, kRegister = HOCP_REGISTER_EXE, kBench = HOCP_BENCH_EXE;
const std::string kRecover = HOCP_RECOVER_EXE, kTrain = HOCP_TRAIN_EXE, kCheckSensor = HOCP_CHECK_SENSOR_EXE;
const std::string kMakeDataset = HOCP_MAKE_DATASET_EXE, kCheckDataset = HOCP_CHECK_DATASET_EXE;
const std::string kDetect = HOCP_DETECT_EXE;

// The scene every synthetic test uses: seed, no occluder, three distractors on the table.
constexpr std::uint64_t kSceneSeed = 3;

std::unique_ptr<ClutteredScene> makeScene(const Mesh& object, std::uint64_t seed)
{
  ClutteredSceneOptions o;
  o.seed = seed;
  o.occluder = false;
  o.distractors = 3;
  return makeClutteredScene(object, o);
}

void writeText(const fs::path& p, const std::string& s)
{
  std::ofstream f(p);
  f << s;
  if (!f)
    throw Error("cannot write " + p.string());
}

/** ASCII PLY of `m` (metres) times `scale`: 1e3 writes millimetres, as BOP stores its
 *  models; without faces, only the vertices (a point cloud). */
void writePly(const fs::path& p, const Mesh& m, float scale, bool faces = true)
{
  std::ostringstream s;
  s << "ply\nformat ascii 1.0\nelement vertex " << m.vertices.size()
    << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (faces)
    s << "element face " << m.triangles.size() << "\nproperty list uchar int vertex_indices\n";
  s << "end_header\n";
  for (const auto& v : m.vertices)
    s << v.x() * scale << ' ' << v.y() * scale << ' ' << v.z() * scale << '\n';
  for (std::size_t i = 0; faces && i < m.triangles.size(); ++i)
    s << "3 " << m.triangles[i][0] << ' ' << m.triangles[i][1] << ' ' << m.triangles[i][2] << '\n';
  writeText(p, s.str());
}

void writePlyMm(const fs::path& p, const Mesh& m) { writePly(p, m, 1e3f); }

std::string cameraJson(const Intrinsics& K)
{
  std::ostringstream s;
  s.precision(10);
  s << "{\"fx\": " << K.fx << ", \"fy\": " << K.fy << ", \"cx\": " << K.cx << ", \"cy\": " << K.cy
    << ", \"width\": " << K.width << ", \"height\": " << K.height << ", \"depth_scale\": 1.0}";
  return s.str();
}

std::string boxArg(const Box& b)
{
  return std::to_string(b.x) + "," + std::to_string(b.y) + "," + std::to_string(b.width) + "," +
         std::to_string(b.height);
}

/** The bad inputs of the refusal tables: scenes, cameras, models and forests that are
 *  wrong in one way each (next to the good ones makeData writes first). */
void makeBadInputs(const fs::path& dir, const Mesh& object, const ClutteredScene& scene)
{
  const Intrinsics& K = scene.K;
  // Scenes: a PCD of no points, an organized one of NaN only, JSON named .pcd, an all-zero
  // depth PNG and one holding metres where millimetres belong (0.8 m stored as 1).
  writeText(dir / "empty.pcd", "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                               "WIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n");
  pcl::PointCloud<pcl::PointXYZ> nan(64, 48, pcl::PointXYZ(NAN, NAN, NAN));
  nan.is_dense = false;
  pcl::io::savePCDFileBinary((dir / "scene_nan.pcd").string(), nan);
  writeText(dir / "foreign.pcd", "{\"fx\": 572.4, \"points\": [1, 2, 3]}\n");
  bop::writeDepthPng((dir / "depth_zero.png").string(), DepthImage(K.width, K.height, 0.f));
  DepthImage metres = scene.depth;
  for (float& z : metres.data)
    z *= 1e-3f; // written as round(z in metres) millimetres
  bop::writeDepthPng((dir / "depth_m_as_mm.png").string(), metres);
  // Degenerate crops inside the object's box at 0.8 m: one valid pixel, one row of pixels
  // (points on a line), and a fronto-parallel plane filling the box.
  const Box ob = scene.object_box;
  const int mid_x = ob.x + ob.width / 2, mid_y = ob.y + ob.height / 2;
  DepthImage one(K.width, K.height, 0.f), line(K.width, K.height, 0.f), plane(K.width, K.height, 0.f);
  one(mid_x, mid_y) = 0.8f;
  for (int x = ob.x; x < ob.x + ob.width; ++x)
    line(x, mid_y) = 0.8f;
  for (int y = ob.y; y < ob.y + ob.height; ++y)
    for (int x = ob.x; x < ob.x + ob.width; ++x)
      plane(x, y) = 0.8f;
  bop::writeDepthPng((dir / "depth_one_point.png").string(), one);
  bop::writeDepthPng((dir / "depth_line.png").string(), line);
  bop::writeDepthPng((dir / "depth_plane.png").string(), plane);
  // Cameras: cut short, without cx and cy, a negative focal length, a principal point far away.
  writeText(dir / "camera_malformed.json", "{\"fx\": 572.4, \"fy\": ");
  writeText(dir / "camera_nokeys.json", "{\"fx\": 572.4, \"fy\": 573.6}");
  Intrinsics bad = K;
  bad.fx = -1;
  writeText(dir / "camera_fx_neg.json", cameraJson(bad));
  bad = K;
  bad.cx = 1e9;
  writeText(dir / "camera_cx_huge.json", cameraJson(bad));
  // The ground truth in metres (gt_mm.txt has it in millimetres).
  {
    std::ostringstream s;
    s.precision(12);
    s << scene.object_pose.matrix() << "\n";
    writeText(dir / "gt_m.txt", s.str());
  }
  // Models: in metres, 1.6 times larger (another object for forest.ihf), vertices only, 5 points.
  writePly(dir / "object_m.ply", object, 1.f);
  writePly(dir / "object_big_mm.ply", object, 1.6e3f);
  writePly(dir / "no_faces.ply", object, 1e3f, false);
  pcl::PointCloud<pcl::PointXYZ> five;
  for (int i = 0; i < 5; ++i)
    five.push_back(pcl::PointXYZ(0.01f * i, 0.02f * (i % 2), 0.03f * (i % 3)));
  pcl::io::savePCDFileASCII((dir / "five_points.pcd").string(), five);
  // Forests: not one at all, its first half, one byte flipped in the middle, format version 2.
  apptest::writeDamagedForests(dir, apptest::readFile(dir / "forest.ihf"));
}

int makeData(const fs::path& dir)
{
  fs::remove_all(dir);
  fs::create_directories(dir);
  const Mesh object = makeDemoObject();
  const auto scene = makeScene(object, kSceneSeed);
  const Intrinsics& K = scene->K;
  bop::writeDepthPng((dir / "depth.png").string(), scene->depth);
  writeText(dir / "camera.json", cameraJson(K));
  writePlyMm(dir / "object_mm.ply", object);
  // Ground truth as a 4x4 matrix, translation in millimetres.
  {
    Eigen::Matrix4d T = scene->object_pose.matrix();
    T.block<3, 1>(0, 3) *= 1e3;
    std::ostringstream s;
    s.precision(12);
    s << T << "\n";
    writeText(dir / "gt_mm.txt", s.str());
  }
  // The coarse box a detector would give, as the benchmark makes it.
  writeText(dir / "box.txt", boxArg(eval::coarseBox(scene->object_box, 1, 0, 0, 0).clipped(K.width, K.height)));
  // The scene as organized clouds (metres and millimetres) and one unorganized crop.
  auto cloud = depthToCloud(scene->depth, K);
  pcl::io::savePCDFileBinary((dir / "scene_m.pcd").string(), *cloud);
  for (auto& p : cloud->points)
    p.getVector3fMap() *= 1e3f;
  pcl::io::savePCDFileBinary((dir / "scene_mm.pcd").string(), *cloud);
  pcl::io::savePCDFileBinary((dir / "unorganized.pcd").string(), *depthToCloud(scene->depth, K, scene->object_box));

  // A tiny forest: registration quality does not matter here, only that it runs.
  IhfTrainingOptions to = IhfTrainingOptions::quick(0.8);
  to.views.level = 1;
  to.views.rolls_deg = {0};
  to.scales = {1.0};
  to.forest.trees = 1;
  to.forest.max_depth = 12;
  trainIhf(object, to)->save((dir / "forest.ihf").string());
  makeBadInputs(dir, object, *scene);

  // A BOP dataset of two frames (scene 1, images 0 and 1) of the object on a table.
  const fs::path bopdir = dir / "bop";
  fs::create_directories(bopdir / "models");
  fs::create_directories(bopdir / "test/000001/depth");
  writePlyMm(bopdir / "models/obj_000001.ply", object);
  const auto b = object.bounds();
  std::ostringstream info;
  info << "{\"1\": {\"diameter\": " << object.diameter() * 1e3 << ", \"min_x\": " << b.min().x() * 1e3
       << ", \"min_y\": " << b.min().y() * 1e3 << ", \"min_z\": " << b.min().z() * 1e3
       << ", \"size_x\": " << b.sizes().x() * 1e3 << ", \"size_y\": " << b.sizes().y() * 1e3
       << ", \"size_z\": " << b.sizes().z() * 1e3 << "}}";
  writeText(bopdir / "models/models_info.json", info.str());
  fs::create_directories(bopdir / "models_eval");
  fs::copy_file(bopdir / "models/obj_000001.ply", bopdir / "models_eval/obj_000001.ply");
  bop::Scene bs;
  bs.scene_id = 1;
  bs.dir = (bopdir / "test/000001").string();
  for (int im = 0; im < 2; ++im) {
    const auto s = makeScene(object, kSceneSeed + 10 + im);
    bop::Frame f;
    f.im_id = im;
    f.K = s->K;
    f.gt.push_back({1, s->object_pose});
    bop::GtInfo gi;
    gi.bbox_obj = gi.bbox_visib = s->object_box;
    gi.visib_fract = s->visible_fraction;
    gi.px_count_all = gi.px_count_valid = gi.px_count_visib = s->object_box.width * s->object_box.height;
    f.info.push_back(gi);
    bs.frames[im] = f;
    bop::writeDepthPng(bop::depthPath(bs, im), s->depth);
  }
  bop::writeScene(bs);
  std::printf("test data in %s\n", dir.c_str());
  return 0;
}

// ---------------------------------------------------------------------------------------------

using apptest::AppRun;
using apptest::expectKeptThenReplaced;
using apptest::quote;
using apptest::readFile;
using apptest::run;

/** A fresh output folder for one test. */
fs::path outDir(const std::string& name)
{
  const fs::path d = kData / "out" / name;
  fs::remove_all(d);
  fs::create_directories(d.parent_path());
  return d;
}

std::string box() { return readFile(kData / "box.txt"); }

/** The table row of `method`: its whitespace-separated fields, empty if there is none. */
std::vector<std::string> tableRow(const std::string& out, const std::string& method)
{
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    std::istringstream f(line);
    std::vector<std::string> tok;
    for (std::string t; f >> t;)
      tok.push_back(t);
    if (tok.size() >= 2 && tok[0] == method && (tok[1] == "yes" || tok[1] == "no"))
      return tok;
  }
  return {};
}

void expectPng(const fs::path& p, int width, int height)
{
  ASSERT_TRUE(fs::exists(p)) << p;
  const cv::Mat img = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty()) << p << " is not a readable PNG";
  EXPECT_EQ(img.cols, width) << p;
  EXPECT_EQ(img.rows, height) << p;
  EXPECT_EQ(img.channels(), 3) << p;
}

/** Centroid of the pixels of one exact BGR colour inside `roi` (away from the legend and the
 *  title); their count in n. */
cv::Point2d colourCentroid(const cv::Mat& img, const cv::Rect& roi, const cv::Vec3b& bgr, int& n)
{
  double sx = 0, sy = 0;
  n = 0;
  const cv::Rect r = roi & cv::Rect(0, 0, img.cols, img.rows);
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x)
      if (img.at<cv::Vec3b>(y, x) == bgr) {
        sx += x;
        sy += y;
        ++n;
      }
  return n ? cv::Point2d(sx / n, sy / n) : cv::Point2d(-1, -1);
}

// The refusal tables: each case is a command line and what its message must say (the input
// it names and what is wrong with it); every case must exit non-zero, without a crash, and
// leave no output behind.

using Args = std::vector<std::string>;

/** `base` with the options of `set` given (replaced, or appended) and those of `drop` left
 *  out (each option and its value). */
Args with(Args base, const std::vector<std::pair<std::string, std::string>>& set, const Args& drop = {})
{
  for (const auto& k : drop) {
    const auto it = std::find(base.begin(), base.end(), k);
    if (it != base.end())
      base.erase(it, it + 2);
  }
  for (const auto& [k, v] : set) {
    const auto it = std::find(base.begin(), base.end(), k);
    if (it != base.end())
      *(it + 1) = v;
    else
      base.insert(base.end(), {k, v});
  }
  return base;
}

struct Refusal {
  Args args;
  std::vector<std::string> says; ///< all of them appear in the app's output
};

void expectRefusals(const std::string& exe, const std::vector<Refusal>& cases, const fs::path& output)
{
  for (const Refusal& c : cases) {
    std::string cmd = fs::path(exe).filename().string();
    for (const auto& a : c.args)
      cmd += " " + a;
    const AppRun r = run(exe, c.args);
    EXPECT_TRUE(r.rc == 1 || r.rc == 2) << "exit " << r.rc << " (1 or 2 expected): " << cmd << "\n" << r.out;
    for (const auto& s : c.says)
      EXPECT_NE(r.out.find(s), std::string::npos) << "no '" << s << "' in the output of " << cmd << "\n" << r.out;
    EXPECT_FALSE(fs::exists(output)) << cmd << " wrote " << output;
  }
}

std::string data(const std::string& name) { return (kData / name).string(); }

// ---------------------------------------------------------------------------------------------

TEST(Compare, SyntheticDepthImageEveryMethodWithForestAndOverlays)
{
  const fs::path out = outDir("compare_png");
  // Every default method but cv-ppf (its training alone takes ~15 s on one core).
  const std::vector<std::string> methods{"icp", "pcl-ppf", "pcl-ppf+icp", "fpfh-sac+icp", "ihf-k0", "ihf", "ihf+icp"};
  std::string list;
  for (const auto& m : methods)
    list += (list.empty() ? "" : ",") + m;
  const AppRun r = run(kCompare, {"--depth", (kData / "depth.png").string(), "--camera",
                                  (kData / "camera.json").string(), "--model", (kData / "object_mm.ply").string(),
                                  "--units", "mm", "--box", box(), "--forest", (kData / "forest.ihf").string(), "--gt",
                                  (kData / "gt_mm.txt").string(), "--methods", list, "--out", out.string()});
  ASSERT_EQ(r.rc, 0) << r.out;
  int correct = 0;
  std::string best;
  double best_err = 1e9;
  for (const auto& m : methods) {
    const auto row = tableRow(r.out, m);
    ASSERT_FALSE(row.empty()) << "no table row for " << m << "\n" << r.out;
    if (row[1] != "yes")
      continue;
    // ... ADD mm, ADD/diam, correct@0.10 are the last three columns.
    ASSERT_GE(row.size(), 4u);
    const double rel = std::stod(row[row.size() - 2]);
    EXPECT_EQ(row.back() == "yes", rel <= 0.10) << m << ": the correct flag disagrees with ADD/diam\n" << r.out;
    if (rel < 0.10)
      ++correct;
    if (rel < best_err) {
      best_err = rel;
      best = m;
    }
  }
  // The object stands unoccluded: at least one method must find it.
  EXPECT_GE(correct, 1) << r.out;
  for (const auto& m : methods)
    expectPng(out / (m + ".png"), 640, 480);
  expectPng(out / "all.png", 640, 480);

  // The best method's outline lies on the ground truth's (white) in its overlay.
  const std::size_t bi = std::size_t(std::find(methods.begin(), methods.end(), best) - methods.begin());
  const cv::Mat img = cv::imread((out / (best + ".png")).string());
  ASSERT_FALSE(img.empty());
  const apps::Rgb c = apps::overlayColour(bi); // the colour of the bi-th method
  int bx, by, bw, bh;
  ASSERT_EQ(std::sscanf(box().c_str(), "%d,%d,%d,%d", &bx, &by, &bw, &bh), 4);
  const cv::Rect roi(bx - 20, by - 20, bw + 40, bh + 40); // the object is in its box
  int n_white = 0, n_est = 0;
  const cv::Point2d cw = colourCentroid(img, roi, {255, 255, 255}, n_white);
  const cv::Point2d ce = colourCentroid(img, roi, {c.b, c.g, c.r}, n_est);
  ASSERT_GT(n_white, 50) << "no ground-truth outline in " << best << ".png";
  ASSERT_GT(n_est, 50) << "no outline in the colour of " << best;
  EXPECT_LT(cv::norm(cw - ce), 15.0) << best << ": outline centroid " << ce << ", ground truth " << cw;
}

TEST(Compare, MillimetrePcdIsRefusedThenConverted)
{
  const fs::path out = outDir("compare_mm");
  const std::string cam = [] {
    const Intrinsics K = Intrinsics::linemod();
    return std::to_string(K.fx) + "," + std::to_string(K.fy) + "," + std::to_string(K.cx) + "," + std::to_string(K.cy);
  }();
  const std::vector<std::string> common{"--scene",   (kData / "scene_mm.pcd").string(),
                                        "--camera",  cam,
                                        "--model",   (kData / "object_mm.ply").string(),
                                        "--box",     box(),
                                        "--methods", "icp"};
  const AppRun bad = run(kCompare, common);
  EXPECT_NE(bad.rc, 0) << bad.out;
  EXPECT_NE(bad.out.find("millimetres"), std::string::npos) << bad.out;
  EXPECT_NE(bad.out.find("--scene-units mm"), std::string::npos) << bad.out;

  std::vector<std::string> args = common;
  args.insert(args.end(), {"--scene-units", "mm"});
  const AppRun good = run(kCompare, args);
  ASSERT_EQ(good.rc, 0) << good.out;
  // The camera stands 0.8 m from the object: the converted median depth is near that.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(good.out, m, std::regex("median depth ([0-9.]+) m"))) << good.out;
  EXPECT_GT(std::stod(m[1]), 0.5);
  EXPECT_LT(std::stod(m[1]), 1.5);
  EXPECT_FALSE(tableRow(good.out, "icp").empty()) << good.out;
}

TEST(Compare, BadInputsGiveClearErrors)
{
  const fs::path out = outDir("compare_refused");
  const Args png{"--depth",   data("depth.png"),
                 "--camera",  data("camera.json"),
                 "--model",   data("object_mm.ply"),
                 "--units",   "mm",
                 "--box",     box(),
                 "--methods", "icp",
                 "--out",     out.string()};
  const Args pcd = with(png, {{"--scene", data("scene_m.pcd")}}, {"--depth", "--camera"});
  // A rotation about z by 90 degrees and t = 800 mm given as metres.
  const std::string gt_mm = "0,-1,0,1,0,0,0,0,1,0,0,800";
  expectRefusals(
      kCompare,
      {
          // Scenes.
          {with(pcd, {{"--scene", data("empty.pcd")}}), {"scene '" + data("empty.pcd") + "'", "holds no points"}},
          {with(pcd, {{"--scene", data("scene_nan.pcd")}}),
           {"scene '" + data("scene_nan.pcd") + "'", "no valid point"}},
          {with(png, {{"--depth", data("depth_zero.png")}}), {data("depth_zero.png") + "'", "has no depth"}},
          {with(png, {{"--depth", data("depth_m_as_mm.png")}}),
           {data("depth_m_as_mm.png") + "'", "nearer than 5 cm", "metres stored where millimetres"}},
          {with(png, {{"--depth", data("depth_one_point.png")}}), {"holds only 1 depth points"}},
          {with(pcd, {{"--scene-units", "mm"}}),
           {data("scene_m.pcd") + "'", "nearer than 5 cm", "Drop --scene-units mm"}},
          {with(pcd, {{"--scene", data("scene_mm.pcd")}}),
           {data("scene_mm.pcd") + "'", "millimetres given as metres", "--scene-units mm"}},
          {with(png, {{"--depth-scale", "1000"}}),
           {data("depth.png") + "'", "--depth-scale 1000", "more than 20 m away"}},
          {with(pcd, {{"--scene", data("foreign.pcd")}}), {data("foreign.pcd") + "'", "not a PCD file"}},
          {with(pcd, {{"--scene", data("unorganized.pcd")}}), {data("unorganized.pcd") + "' is not organized"}},
          {with(png, {{"--scene", data("depth.png")}}, {"--depth"}), {data("depth.png") + "'", "organized .pcd"}},
          // Boxes.
          {with(png, {{"--box", "10,10,0,40"}}), {"--box 10,10,0,40 is empty"}},
          {with(png, {{"--box", "700,500,40,40"}}), {"--box 700,500,40,40 lies outside the 640x480 image"}},
          {with(png, {}, {"--box"}), {"--box is required"}},
          // Cameras.
          {with(png, {{"--camera", data("camera_malformed.json")}}),
           {data("camera_malformed.json") + "'", "parse error"}},
          {with(png, {{"--camera", data("camera_nokeys.json")}}), {data("camera_nokeys.json") + "'", "'cx' not found"}},
          {with(png, {{"--camera", data("camera_fx_neg.json")}}),
           {data("camera_fx_neg.json") + "'", "focal lengths must be positive"}},
          {with(png, {{"--camera", data("camera_cx_huge.json")}}),
           {data("camera_cx_huge.json") + "'", "principal point"}},
          {with(png, {{"--camera", data("no_camera.json")}}), {data("no_camera.json") + "' does not exist"}},
          // Models.
          {with(png, {{"--model", data("no_such_model.ply")}}), {data("no_such_model.ply") + "' does not exist"}},
          {with(png, {{"--model", data("object_m.ply")}}), {data("object_m.ply") + "'", "probably in metres"}},
          {with(png, {{"--model", data("object_mm.ply")}, {"--units", "m"}}),
           {data("object_mm.ply") + "'", "probably in millimetres"}},
          {with(png, {{"--model", data("five_points.pcd")}}), {data("five_points.pcd") + "'", "has 5 finite points"}},
          {with(png, {{"--model", data("foreign.pcd")}}), {data("foreign.pcd") + "'", "not a PCD file"}},
          // Forests.
          {with(png, {{"--forest", data("foreign.ihf")}, {"--methods", "ihf"}}),
           {data("foreign.ihf") + "'", "not a HoCP forest file"}},
          {with(png, {{"--forest", data("truncated.ihf")}, {"--methods", "ihf"}}),
           {data("truncated.ihf") + "'", "truncated"}},
          {with(png, {{"--forest", data("flipped.ihf")}, {"--methods", "ihf"}}),
           {data("flipped.ihf") + "'", "checksum mismatch"}},
          {with(png, {{"--forest", data("future.ihf")}, {"--methods", "ihf"}}),
           {data("future.ihf") + "'", "format version 99 is newer"}},
          {with(png, {{"--methods", "ihf"}}), {"ihf needs --forest"}},
          {with(png, {{"--methods", "no-such-method"}}), {"no-such-method"}},
          // Ground truths: not a rotation, millimetres given as metres and the reverse.
          {with(png, {{"--gt", "1,0,0,0,1,0,0,0,2,0,0,800"}}), {"--gt", "not a rotation"}},
          {with(png, {{"--gt", gt_mm}, {"--gt-units", "m"}}), {"--gt", "probably millimetres"}},
          {with(png, {{"--gt", data("gt_m.txt")}, {"--gt-units", "mm"}}),
           {"--gt file '" + data("gt_m.txt") + "'", "probably metres"}},
          {with(png, {{"--gt-file", data("gt_m.txt")}}), {"--gt takes the file now"}},
      },
      out);

  // A forest of another object (the model 1.6 times larger) is a warning, not an error:
  // the methods that do not use it still run.
  const AppRun r =
      run(kCompare, with(png, {{"--model", data("object_big_mm.ply")}, {"--forest", data("forest.ihf")}}, {"--out"}));
  EXPECT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("warning: the forest's object is"), std::string::npos) << r.out;
  EXPECT_FALSE(tableRow(r.out, "icp").empty()) << r.out;
}

TEST(Compare, ExistingOverlayIsKeptWithoutOverwrite)
{
  const fs::path out = outDir("compare_overwrite");
  fs::create_directories(out);
  const std::vector<std::string> args{"--depth",   (kData / "depth.png").string(),
                                      "--camera",  (kData / "camera.json").string(),
                                      "--model",   (kData / "object_mm.ply").string(),
                                      "--box",     box(),
                                      "--methods", "icp",
                                      "--out",     out.string()};
  fs::remove(out / "all.png");
  const AppRun ok = expectKeptThenReplaced(kCompare, args, out / "icp.png", 1).replaced;
  ASSERT_EQ(ok.rc, 0) << ok.out;
  expectPng(out / "icp.png", 640, 480);
  expectPng(out / "all.png", 640, 480);
}

TEST(Compare, RealKinectCloudWithAScanModel)
{
  // PCL's milk carton scene and the carton scan in its own frame, with the pose given in
  // ../shared/data/pcl_milk/SOURCE.md (x_scene = R x_model + t, metres).
  const fs::path milk = fs::path(HOCP_SHARED_DATA) / "pcl_milk";
  ASSERT_TRUE(fs::exists(milk / "milk_cartoon_all_small_clorox.pcd")) << "missing shared data " << milk;
  // The box: the carton's scene points (milk.pcd is an exact crop of the scene) projected
  // with the cloud's intrinsics, grown by 10% per side.
  pcl::PointCloud<pcl::PointXYZ> crop;
  ASSERT_EQ(pcl::io::loadPCDFile((milk / "milk.pcd").string(), crop), 0);
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const auto& p : crop) {
    const double u = 525 * p.x / p.z + 319.5, v = 525 * p.y / p.z + 239.5;
    x0 = std::min(x0, u), x1 = std::max(x1, u), y0 = std::min(y0, v), y1 = std::max(y1, v);
  }
  const double mx = 0.1 * (x1 - x0), my = 0.1 * (y1 - y0);
  const Box b{int(x0 - mx), int(y0 - my), int(x1 - x0 + 2 * mx), int(y1 - y0 + 2 * my)};
  const fs::path out = outDir("compare_milk");
  const AppRun r = run(kCompare, {"--scene", (milk / "milk_cartoon_all_small_clorox.pcd").string(), "--model",
                                  (milk / "milk_model_frame.pcd").string(), "--box", boxArg(b), "--gt",
                                  "0.9688794141,-0.1197122098,0.2166602590,-0.1168268333,-0.9928086356,-0.0261247812,"
                                  "0.2182296314,0.0000000307,-0.9758974475,-0.1589655619,-0.2124980821,0.0421253694",
                                  "--methods", "pcl-ppf+icp", "--out", out.string()});
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("(point cloud)"), std::string::npos) << r.out;
  const auto row = tableRow(r.out, "pcl-ppf+icp");
  ASSERT_FALSE(row.empty()) << r.out;
  ASSERT_EQ(row[1], "yes") << r.out;
  EXPECT_LT(std::stod(row[row.size() - 2]), 0.10) << r.out;
  EXPECT_EQ(row.back(), "yes");
  expectPng(out / "pcl-ppf+icp.png", 640, 480);
  expectPng(out / "all.png", 640, 480);
}

// An overlay zoomed to the box, with the output filled and shaded by its depth and the
// pixels clutter removal dropped tinted: where each lands in the picture.
TEST(Overlay, ZoomShadesTheOutputAndTintsTheRemovedPixels)
{
  const Intrinsics K = Intrinsics::linemod();
  const DepthImage depth(K.width, K.height, 0.8f);
  const Box box{300, 200, 40, 30};
  // The object covers 310..329 x 205..224, nearer to the left.
  const apps::Silhouette silhouette = [&](const Pose&, LabelImage& labels, DepthImage* d) {
    labels = LabelImage(K.width, K.height, 0);
    if (d)
      *d = DepthImage(K.width, K.height, 0.f);
    for (int y = 205; y < 225; ++y)
      for (int x = 310; x < 330; ++x) {
        labels(x, y) = 1;
        if (d)
          (*d)(x, y) = 0.7f + 0.002f * float(x - 310);
      }
  };
  apps::Overlay o;
  o.box = box;
  o.poses = {{Pose::Identity(), "output", {0, 230, 0}, 1}};
  o.shaded = {0};
  Image<std::uint8_t> kept(box.width, box.height, 0);
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width / 2; ++x)
      kept(x, y) = 1; // the left half kept, the right half removed
  o.kept = kept;
  o.zoom = true;
  const std::vector<std::uint8_t> img = apps::renderOverlay(depth, K, silhouette, o);
  ASSERT_EQ(img.size(), std::size_t(K.width) * K.height * 3);                       // the PNG keeps the image's size
  auto at = [&](int x, int y) { return &img[(std::size_t(y) * K.width + x) * 3]; }; // BGR
  // Twice the box (80 x 60 px) fills 640 x 480: the box spans columns 160..479.
  int left = K.width, right = -1;
  for (int x = 0; x < K.width; ++x) {
    const std::uint8_t* p = at(x, 120);
    if (p[0] == 255 && p[1] == 255 && p[2] == 0) {
      left = std::min(left, x);
      right = std::max(right, x);
    }
  }
  EXPECT_NEAR(left, 160, 8);
  EXPECT_NEAR(right, 479, 8);
  // The silhouette (zoomed to 240..399 x 160..319) is green and brighter where nearer.
  const std::uint8_t *near = at(250, 240), *far = at(390, 240);
  EXPECT_GT(near[1], near[2] + 40);
  EXPECT_GT(near[1], far[1] + 20);
  // Removed pixels (the box's right half, outside the silhouette) are magenta, kept ones grey.
  const std::uint8_t *removed = at(450, 340), *kept_px = at(200, 340);
  EXPECT_GT(int(removed[0]), int(removed[1]) + 60);
  EXPECT_GT(int(removed[2]), int(removed[1]) + 60);
  EXPECT_EQ(kept_px[0], kept_px[1]);
  EXPECT_EQ(kept_px[1], kept_px[2]);
}

TEST(Overlay, ThePosesColoursAreNotTheRemovedCluttersNorTheBoxsNorTheTruths)
{
  for (std::size_t i = 0; i < 10; ++i) {
    const apps::Rgb c = apps::overlayColour(i);
    const bool magenta = c.r > 150 && c.b > 150 && c.g<100, white = c.r> 200 && c.g > 200 && c.b > 200;
    const bool cyan = c.r < 60 && c.g > 200 && c.b > 200;
    EXPECT_FALSE(magenta || white || cyan) << "colour " << i << ": " << int(c.r) << "," << int(c.g) << "," << int(c.b);
    for (std::size_t j = 0; j < i; ++j) {
      const apps::Rgb d = apps::overlayColour(j);
      EXPECT_GT(std::abs(c.r - d.r) + std::abs(c.g - d.g) + std::abs(c.b - d.b), 60) << i << " vs " << j;
    }
  }
}

TEST(Register, OverlayEachWritesOnePngPerIteration)
{
  const fs::path out = outDir("register");
  fs::create_directories(out);
  const std::vector<std::string> args{"--forest",       (kData / "forest.ihf").string(),
                                      "--depth",        (kData / "depth.png").string(),
                                      "--camera",       (kData / "camera.json").string(),
                                      "--box",          box(),
                                      "--iterations",   "2",
                                      "--overlay-each", (out / "it").string(),
                                      "--overlay",      (out / "all.png").string()};
  const AppRun r = run(kRegister, args);
  ASSERT_EQ(r.rc, 0) << r.out;
  for (int k = 0; k <= 2; ++k)
    expectPng(out / ("it_k" + std::to_string(k) + ".png"), 640, 480);
  EXPECT_FALSE(fs::exists(out / "it_k3.png"));
  expectPng(out / "all.png", 640, 480);

  // Again without --overwrite: refused before any work, the files stay as they were.
  const std::string before = readFile(out / "it_k1.png");
  const AppRun again = run(kRegister, args);
  EXPECT_EQ(again.rc, 2) << again.out;
  EXPECT_NE(again.out.find("exists (use --overwrite"), std::string::npos) << again.out;
  EXPECT_EQ(readFile(out / "it_k1.png"), before);
}

TEST(Register, BadInputsGiveClearErrors)
{
  const fs::path out = outDir("register_refused");
  fs::create_directories(out);
  const fs::path overlay = out / "overlay.png";
  const Args ok{"--forest",  data("forest.ihf"),  "--depth", data("depth.png"),
                "--camera",  data("camera.json"), "--box",   box(),
                "--overlay", overlay.string()};
  expectRefusals(
      kRegister,
      {
          // Depth images.
          {with(ok, {{"--depth", data("depth_zero.png")}}), {data("depth_zero.png") + "'", "has no depth"}},
          {with(ok, {{"--depth", data("depth_m_as_mm.png")}}),
           {data("depth_m_as_mm.png") + "'", "nearer than 5 cm", "depth scale"}},
          {with(ok, {{"--depth-scale", "1000"}}), {data("depth.png") + "'", "--depth-scale 1000", "more than 20 m"}},
          {with(ok, {{"--depth-scale", "0"}}), {"--depth-scale must be a positive number"}},
          {with(ok, {{"--ihf-options", "iterate_below=0.6"}}), {"iterate_below", "does not refine"}},
          {with(ok, {{"--depth", data("foreign.pcd")}}), {data("foreign.pcd")}},
          {with(ok, {{"--depth", data("depth_one_point.png")}}), {"no pose", "at one point"}},
          {with(ok, {{"--depth", data("depth_line.png")}}), {"no pose", "on a line"}},
          {with(ok, {{"--depth", data("no_such.png")}}), {data("no_such.png")}},
          // Boxes.
          {with(ok, {{"--box", "10,10,0,40"}}), {"--box 10,10,0,40 is empty", "w and h must be >= 1"}},
          {with(ok, {{"--box", "10,10,40,-3"}}), {"--box 10,10,40,-3 is empty"}},
          {with(ok, {{"--box", "700,500,40,40"}}), {"--box 700,500,40,40 lies outside the 640x480", "depth.png'"}},
          {with(ok, {{"--box", "10.5,10,40,40"}}), {"--box takes whole pixels"}},
          {with(ok, {{"--box", "10,10,40"}}), {"--box takes x,y,w,h"}},
          // Cameras.
          {with(ok, {{"--camera", data("camera_malformed.json")}}),
           {data("camera_malformed.json") + "'", "parse error"}},
          {with(ok, {{"--camera", data("camera_nokeys.json")}}), {data("camera_nokeys.json") + "'", "'cx' not found"}},
          {with(ok, {{"--camera", data("camera_fx_neg.json")}}),
           {data("camera_fx_neg.json") + "'", "focal lengths must be positive"}},
          {with(ok, {{"--camera", data("camera_cx_huge.json")}}),
           {data("camera_cx_huge.json") + "'", "principal point"}},
          {with(ok, {{"--camera", "-1,572,320,240"}}), {"--camera '-1,572,320,240'", "focal lengths must be positive"}},
          // Forests.
          {with(ok, {{"--forest", data("no_such.ihf")}}), {data("no_such.ihf") + "'", "cannot open"}},
          {with(ok, {{"--forest", data("foreign.ihf")}}), {data("foreign.ihf") + "'", "not a HoCP forest file"}},
          {with(ok, {{"--forest", data("truncated.ihf")}}), {data("truncated.ihf") + "'", "truncated"}},
          {with(ok, {{"--forest", data("flipped.ihf")}}), {data("flipped.ihf") + "'", "checksum mismatch"}},
          {with(ok, {{"--forest", data("future.ihf")}}), {data("future.ihf") + "'", "format version 99 is newer"}},
      },
      overlay);
}

TEST(Register, PlaneSceneAndABoxPartlyOutsideTheImage)
{
  const Args base{"--forest", data("forest.ihf"), "--camera", data("camera.json")};
  // A plane filling the box: a pose or "no pose", never a crash.
  const AppRun p = run(kRegister, with(base, {{"--depth", data("depth_plane.png")}, {"--box", box()}}));
  EXPECT_TRUE(p.rc == 0 || p.rc == 1) << "exit " << p.rc << "\n" << p.out;
  EXPECT_NE(p.out.find(p.rc == 0 ? "iteration 0: t = [" : "no pose"), std::string::npos) << p.out;
  // The box stretched 40 px beyond the image's left edge: clipped, and the object registers.
  std::istringstream b(box());
  std::vector<int> v;
  for (std::string item; std::getline(b, item, ',');)
    v.push_back(std::stoi(item));
  ASSERT_EQ(v.size(), 4u);
  const std::string outside =
      "-40," + std::to_string(v[1]) + "," + std::to_string(v[0] + v[2] + 40) + "," + std::to_string(v[3]);
  const AppRun o = run(kRegister, with(base, {{"--depth", data("depth.png")}, {"--box", outside}}));
  EXPECT_EQ(o.rc, 0) << o.out;
  EXPECT_NE(o.out.find("iteration 0: t = ["), std::string::npos) << o.out;
}

Pose poseOfJson(const nlohmann::json& rows)
{
  Pose p = Pose::Identity();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      p.matrix()(r, c) = rows.at(std::size_t(r)).at(std::size_t(c)).get<double>();
  return p;
}

TEST(Register, JsonAndPoseFileHoldThePrintedOutputAndTheErrorAgainstTheTruth)
{
  const fs::path out = outDir("register_json");
  fs::create_directories(out);
  const Args args{"--forest", data("forest.ihf"),         "--depth", data("depth.png"),
                  "--camera", data("camera.json"),        "--box",   box(),
                  "--gt",     data("gt_m.txt"),           "--json",  (out / "r.json").string(),
                  "--pose",   (out / "pose.txt").string()};
  const AppRun r = run(kRegister, args);
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto j = nlohmann::json::parse(readFile(out / "r.json"));
  const auto& its = j.at("iterations");
  ASSERT_EQ(its.size(), 6u); // k = 5 refinements after the first registration
  // The output is the best-scoring iteration (the last of equals), and the file says which.
  const std::size_t k = j.at("output_iteration").get<std::size_t>();
  for (std::size_t i = 0; i < its.size(); ++i)
    if (i > k)
      EXPECT_LT(its[i].at("score").get<double>(), its[k].at("score").get<double>()) << i;
    else
      EXPECT_LE(its[i].at("score").get<double>(), its[k].at("score").get<double>()) << i;
  EXPECT_EQ(poseOfJson(j.at("pose")).matrix(), poseOfJson(its[k].at("pose")).matrix());
  EXPECT_EQ(j.at("score").get<double>(), its[k].at("score").get<double>());
  EXPECT_NE(r.out.find("output: iteration " + std::to_string(k) + " ("), std::string::npos) << r.out;
  // The error is ADD against --gt, as printed, and the truth read back is the scene's pose.
  const Pose gt = poseOfJson(j.at("ground_truth"));
  const auto model = IhfModel::load(data("forest.ihf"));
  EXPECT_NEAR(j.at("error").get<double>(), eval::addError(model->points(), gt, poseOfJson(j.at("pose"))), 1e-12);
  char printed[64];
  std::snprintf(printed, sizeof printed, "ADD %.1f mm", j.at("error").get<double>() * 1e3);
  EXPECT_NE(r.out.find(printed), std::string::npos) << printed << "\n" << r.out;
  EXPECT_EQ(j.at("correct").get<bool>(), j.at("error").get<double>() <= 0.1 * model->info.diameter);
  EXPECT_FALSE(j.at("hypotheses").empty());

  // The pose file is the output in the form --gt reads: registering against it gives 0.
  const AppRun again =
      run(kRegister,
          with(args, {{"--gt", (out / "pose.txt").string()}, {"--json", (out / "again.json").string()}}, {"--pose"}));
  ASSERT_EQ(again.rc, 0) << again.out;
  const auto j2 = nlohmann::json::parse(readFile(out / "again.json"));
  EXPECT_LT(j2.at("error").get<double>(), 1e-6); // printed to 17 digits, re-orthonormalised
  EXPECT_TRUE(j2.at("correct").get<bool>());
}

TEST(Register, AnOrganizedPcdSceneAsInTheOtherTools)
{
  const fs::path out = outDir("register_pcd");
  fs::create_directories(out);
  const Args png{"--forest", data("forest.ihf"),  "--depth", data("depth.png"),
                 "--camera", data("camera.json"), "--box",   box(),
                 "--gt",     data("gt_m.txt"),    "--json",  (out / "png.json").string()};
  // The same scene as a cloud in metres; no --camera: fitted to its points.
  const Args pcd =
      with(png, {{"--scene", data("scene_m.pcd")}, {"--json", (out / "pcd.json").string()}}, {"--depth", "--camera"});
  const AppRun a = run(kRegister, png), b = run(kRegister, pcd);
  ASSERT_EQ(a.rc, 0) << a.out;
  ASSERT_EQ(b.rc, 0) << b.out;
  const auto ja = nlohmann::json::parse(readFile(out / "png.json"));
  const auto jb = nlohmann::json::parse(readFile(out / "pcd.json"));
  const double diameter = IhfModel::load(data("forest.ihf"))->info.diameter;
  // Both read the same points: the poses agree to a fraction of the error tolerance.
  const Eigen::Vector3d ta = poseOfJson(ja.at("pose")).translation(), tb = poseOfJson(jb.at("pose")).translation();
  EXPECT_LT((ta - tb).norm(), 0.05 * diameter) << a.out << b.out;
  EXPECT_NEAR(ja.at("error").get<double>(), jb.at("error").get<double>(), 0.05 * diameter);
  // The cloud's failures name the file, as hocp_compare's do.
  const Args refused = with(pcd, {{"--json", (out / "never.json").string()}});
  expectRefusals(
      kRegister,
      {
          {with(refused, {{"--scene", data("unorganized.pcd")}}), {data("unorganized.pcd") + "' is not organized"}},
          {with(refused, {{"--scene", data("scene_mm.pcd")}}),
           {data("scene_mm.pcd") + "'", "millimetres given as metres", "--scene-units mm"}},
          {with(refused, {{"--depth", data("depth.png")}}), {"one of them"}},
      },
      out / "never.json");
}

TEST(Register, DepthInAnotherUnitIsRefusedUnlessAllowed)
{
  // The PNG's millimetres read as tenths of a millimetre would be 0.08 m; as ten times
  // millimetres (--depth-scale 10), 8 m: inside the 5 cm - 20 m bounds, ten times farther
  // than the forest's training distance.
  const Args args{
      "--forest", data("forest.ihf"), "--depth", data("depth.png"), "--camera", data("camera.json"), "--box",
      box(),      "--depth-scale",    "10",      "--iterations",    "0"};
  AppRun r = run(kRegister, args);
  EXPECT_EQ(r.rc, 1) << r.out;
  // 8 m is ten times the 0.8 m the forest was trained at; the box, 9 times the object's size.
  EXPECT_NE(r.out.find("depth in another unit"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--allow-unusual-scale"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("iteration 0:"), std::string::npos) << "a pose was printed\n" << r.out;
  Args allowed = args;
  allowed.push_back("--allow-unusual-scale");
  r = run(kRegister, allowed);
  EXPECT_TRUE(r.rc == 0 || r.rc == 1) << r.out;
  EXPECT_NE(r.out.find("hocp_register: warning: "), std::string::npos) << r.out;
}

/** Every tool answers --help and --version, and refuses what it does not take by name. */
TEST(CommandLine, EveryToolTakesTheSameFlagForms)
{
  for (const std::string& exe :
       {kTrain, kRegister, kCompare, kRecover, kBench, kMakeDataset, kCheckDataset, kCheckSensor, kDetect}) {
    const std::string tool = fs::path(exe).filename().string();
    AppRun r = run(exe, {"--version"});
    EXPECT_EQ(r.rc, 0) << tool << "\n" << r.out;
    EXPECT_EQ(r.out.rfind(tool + ": HoCP ", 0), 0u) << r.out;
    r = run(exe, {"--help"});
    EXPECT_EQ(r.rc, 0) << tool << "\n" << r.out;
    EXPECT_EQ(r.out.rfind("usage: " + tool, 0), 0u) << r.out;
    EXPECT_NE(r.out.find("--version"), std::string::npos) << r.out;
    EXPECT_EQ(run(exe, {"-h"}).out, r.out) << tool;
    r = run(exe, {"--no-such-flag", "1"});
    EXPECT_EQ(r.rc, 2) << tool << "\n" << r.out;
    EXPECT_NE(r.out.find("unrecognised option '--no-such-flag'"), std::string::npos) << r.out;
    r = run(exe, {"stray"});
    EXPECT_EQ(r.rc, 2) << tool << "\n" << r.out;
    EXPECT_NE(r.out.find("unexpected argument 'stray'"), std::string::npos) << r.out;
    r = run(exe, {"--help=1"}); // a flag that takes no value
    EXPECT_EQ(r.rc, 2) << tool << "\n" << r.out;
  }
  // --flag=value is --flag value; a flag twice, an untyped value and a prefix are refused.
  const Args ok{"--forest", data("forest.ihf"),  "--depth", data("depth.png"),
                "--camera", data("camera.json"), "--box",   box()};
  AppRun r = run(kRegister, {"--forest=" + data("forest.ihf"), "--depth=" + data("depth.png"),
                             "--camera=" + data("camera.json"), "--box=700,500,40,40"});
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("--box 700,500,40,40 lies outside the 640x480"), std::string::npos) << r.out;
  Args twice = ok;
  twice.insert(twice.end(), {"--box", box()});
  r = run(kRegister, twice);
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--box is given twice"), std::string::npos) << r.out;
  r = run(kRegister, with(ok, {{"--iterations", "2.5"}}));
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--iterations: '2.5' is not a whole number"), std::string::npos) << r.out;
  r = run(kRegister, with(ok, {{"--iter", "2"}}));
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("unrecognised option '--iter'"), std::string::npos) << r.out;
  // Negative numbers are values, not flags.
  r = run(kRegister, with(ok, {{"--box", "-40,10,100,100"}, {"--iterations", "0"}}));
  EXPECT_EQ(r.rc, 0) << r.out;
  // The inference options' keys, with their defaults, are in --help.
  for (const std::string& exe : {kRegister, kCompare, kRecover, kBench}) {
    r = run(exe, {"--help"});
    EXPECT_NE(r.out.find("stride=6"), std::string::npos) << exe << "\n" << r.out;
  }
  // --depth is a depth image in every tool: hocp_train's tree depth is --tree-depth.
  r = run(kTrain, {"--depth", "8"});
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--tree-depth"), std::string::npos) << r.out;
}

/** hocp_recover on the generated scene with ICP only: one perturbation level, few trials. */
Args recoverArgs(const fs::path& report, const std::string& trials = "1")
{
  return {"--depth",        data("depth.png"),
          "--camera",       data("camera.json"),
          "--model",        data("object_mm.ply"),
          "--units",        "mm",
          "--gt",           data("gt_m.txt"),
          "--methods",      "icp",
          "--trials",       trials,
          "--rotations",    "5",
          "--translations", "10",
          "--out",          report.string()};
}

TEST(Recover, BadInputsGiveClearErrors)
{
  const fs::path out = outDir("recover_refused");
  fs::create_directories(out);
  const fs::path report = out / "report.md";
  const Args png = recoverArgs(report);
  const Args pcd = with(png, {{"--scene", data("scene_m.pcd")}}, {"--depth", "--camera"});
  const Args cloud = with(png, {{"--cloud-model", data("five_points.pcd")}}, {"--model"});
  expectRefusals(
      kRecover,
      {
          // Scenes.
          {with(pcd, {{"--scene", data("empty.pcd")}}), {"scene '" + data("empty.pcd") + "'", "holds no points"}},
          {with(pcd, {{"--scene", data("scene_nan.pcd")}}),
           {"scene '" + data("scene_nan.pcd") + "'", "no valid point"}},
          {with(pcd, {{"--scene", data("scene_mm.pcd")}}), {data("scene_mm.pcd") + "'", "millimetres given as metres"}},
          {with(pcd, {{"--scene", data("foreign.pcd")}}), {data("foreign.pcd") + "'", "not a PCD file"}},
          {with(pcd, {{"--scene", data("unorganized.pcd")}}), {data("unorganized.pcd") + "' is not organized"}},
          {with(png, {{"--depth", data("depth_zero.png")}}), {data("depth_zero.png") + "'", "has no depth"}},
          {with(png, {{"--depth", data("depth_m_as_mm.png")}}),
           {data("depth_m_as_mm.png") + "'", "nearer than 5 cm", "metres stored where millimetres"}},
          {with(png, {{"--depth-scale", "1000"}}), {data("depth.png") + "'", "--depth-scale 1000", "more than 20 m"}},
          // Cameras.
          {with(png, {{"--camera", data("camera_malformed.json")}}),
           {data("camera_malformed.json") + "'", "parse error"}},
          {with(png, {{"--camera", data("camera_nokeys.json")}}), {data("camera_nokeys.json") + "'", "'cx' not found"}},
          {with(png, {{"--camera", data("camera_fx_neg.json")}}),
           {data("camera_fx_neg.json") + "'", "focal lengths must be positive"}},
          {with(png, {{"--camera", data("camera_cx_huge.json")}}),
           {data("camera_cx_huge.json") + "'", "principal point"}},
          // Models.
          {with(png, {{"--model", data("no_such.ply")}}), {data("no_such.ply") + "'", "cannot open"}},
          {with(png, {{"--model", data("no_faces.ply")}}), {data("no_faces.ply") + "'", "no usable triangles"}},
          {with(png, {{"--model", data("object_m.ply")}}), {data("object_m.ply") + "'", "probably in metres"}},
          {with(png, {{"--units", "m"}}), {data("object_mm.ply") + "'", "probably in millimetres"}},
          {cloud, {data("five_points.pcd") + "'", "has 5 finite points"}},
          {with(cloud, {{"--cloud-model", data("foreign.pcd")}}), {data("foreign.pcd") + "'", "not a PCD file"}},
          // Ground truths: in millimetres, behind the camera.
          {with(png, {{"--gt", data("gt_mm.txt")}, {"--gt-units", "m"}}),
           {"--gt file '" + data("gt_mm.txt") + "'", "probably millimetres"}},
          {with(png, {{"--gt", "1,0,0,0,1,0,0,0,1,0,0,-0.8"}}), {"--gt does not project into the scene's image"}},
          // Forests.
          {with(png, {{"--forest", data("no_such.ihf")}}), {data("no_such.ihf") + "'", "cannot open"}},
          {with(png, {{"--forest", data("foreign.ihf")}}), {data("foreign.ihf") + "'", "not a HoCP forest file"}},
          {with(png, {{"--forest", data("truncated.ihf")}}), {data("truncated.ihf") + "'", "truncated"}},
          {with(png, {{"--forest", data("flipped.ihf")}}), {data("flipped.ihf") + "'", "checksum mismatch"}},
          {with(png, {{"--forest", data("future.ihf")}}), {data("future.ihf") + "'", "format version 99 is newer"}},
          // The report's file.
          {with(png, {{"--out", out.string()}}), {"--out '" + out.string() + "' is a folder"}},
          {with(png, {{"--out", (out / "no/such/report.md").string()}}), {"no folder"}},
          {with(png, {{"--trials", "0"}}), {"--trials must be 1..100000"}},
      },
      report);
}

TEST(Recover, FindsTheKnownPoseAndKeepsAnExistingReport)
{
  const fs::path out = outDir("recover");
  fs::create_directories(out);
  const fs::path report = out / "report.md";
  const AppRun r = expectKeptThenReplaced(kRecover, recoverArgs(report, "2"), report, 2).replaced;
  ASSERT_EQ(r.rc, 0) << r.out;
  // ICP from 5 degrees and 10 mm off the known pose of an unoccluded object: both trials
  // end within 0.10 of the diameter of it (the table's "all" row: correct/trials, ...).
  std::smatch m;
  const std::string text = readFile(report);
  ASSERT_TRUE(std::regex_search(text, m, std::regex(R"(\| all \| \| \| \*\*([0-9]+)/([0-9]+), ([0-9.]+|-) mm)")))
      << text;
  EXPECT_EQ(m[2], "2") << text;
  EXPECT_EQ(m[1], "2") << "ICP did not recover the known pose\n" << text;
  EXPECT_NE(r.out.find(text), std::string::npos) << "the report differs from what was printed";

  // A forest of another object (the model 1.6 times larger) is a warning; the run goes on.
  const AppRun w = run(kRecover, with(recoverArgs(out / "big.md"),
                                      {{"--model", data("object_big_mm.ply")}, {"--forest", data("forest.ihf")}}));
  EXPECT_EQ(w.rc, 0) << w.out;
  EXPECT_NE(w.out.find("is it the forest of this model?"), std::string::npos) << w.out;
}

/** hocp_train with a configuration small enough to train in seconds. */
Args trainArgs(const fs::path& forest)
{
  return {"--model",      data("object_mm.ply"),
          "--units",      "mm",
          "--out",        forest.string(),
          "--level",      "0",
          "--rolls",      "0",
          "--scales",     "1",
          "--radii",      "0.8",
          "--patches",    "20",
          "--N",          "48",
          "--d",          "128",
          "--trees",      "1",
          "--tree-depth", "8",
          "--min-leaf",   "8",
          "--templates",  "5",
          "--thresholds", "5"};
}

TEST(Train, BadInputsGiveClearErrors)
{
  const fs::path out = outDir("train_refused");
  fs::create_directories(out);
  const fs::path forest = out / "forest.ihf";
  const Args ok = trainArgs(forest);
  const Args cloud = with(ok, {{"--cloud-model", data("five_points.pcd")}}, {"--model"});
  expectRefusals(
      kTrain,
      {
          {with(ok, {{"--model", data("no_such.ply")}}), {data("no_such.ply") + "'", "cannot open"}},
          {with(ok, {{"--model", data("no_faces.ply")}}), {data("no_faces.ply") + "'", "no usable triangles"}},
          {with(ok, {{"--model", data("object_m.ply")}}), {data("object_m.ply") + "'", "probably in metres"}},
          {with(ok, {{"--units", "m"}}), {data("object_mm.ply") + "'", "probably in millimetres"}},
          {with(ok, {{"--units", "cm"}}), {"--units must be mm, m or auto"}},
          {cloud, {data("five_points.pcd") + "'", "has 5 finite points"}},
          {with(cloud, {{"--cloud-model", data("foreign.pcd")}}), {data("foreign.pcd") + "'", "not a PCD file"}},
          {with(cloud, {{"--cloud-model", data("no_faces.ply")}, {"--units", "m"}}),
           {data("no_faces.ply") + "'", "probably in millimetres"}},
          {with(ok, {{"--out", out.string()}}), {"--out '" + out.string() + "' is a folder"}},
          {with(ok, {{"--out", (out / "no/such/forest.ihf").string()}}), {"no folder '"}},
          {with(ok, {{"--radii", "800"}}), {"--radii are metres"}},
          {with(ok, {{"--window", "adaptive"}}), {"--window is 'adaptive'", "not one of fixed, paper"}},
          {with(ok, {{"--solver", "slow"}}), {"--solver is 'slow'", "multilevel, least_squares"}},
      },
      forest);
}

TEST(Train, ExistingForestIsKeptWithoutOverwriteAndReplacedWithIt)
{
  const fs::path out = outDir("train");
  fs::create_directories(out);
  const fs::path forest = out / "forest.ihf";
  const auto [refused, r] = expectKeptThenReplaced(kTrain, trainArgs(forest), forest, 2);
  EXPECT_EQ(refused.out.find("triangles,"), std::string::npos) << "refused after loading the model\n" << refused.out;
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto model = IhfModel::load(forest.string()); // a forest of the object, in metres
  EXPECT_NEAR(model->info.diameter, makeDemoObject().diameter(), 1e-3);
  EXPECT_EQ(model->options.hocp.d, 128);
  // No --g or --window: the library's training defaults.
  EXPECT_NEAR(model->options.hocp.g, 1.0 / 3.0, 1e-12);
  EXPECT_EQ(model->options.hocp.window, WindowMode::Fixed);
}

TEST(Train, PresetsNameTheConfigurationsAndTrainingShowsItsProgress)
{
  const fs::path out = outDir("train_presets");
  fs::create_directories(out);
  // The paper's g = 1/2 and window, under flags that make it train in seconds.
  const fs::path paper = out / "paper.ihf";
  AppRun r = run(kTrain, with(trainArgs(paper), {{"--preset", "paper"}}));
  ASSERT_EQ(r.rc, 0) << r.out;
  auto model = IhfModel::load(paper.string());
  EXPECT_EQ(model->options.hocp.g, 0.5);
  EXPECT_EQ(model->options.hocp.window, WindowMode::PaperLiteral);
  EXPECT_EQ(model->options.hocp.d, 128); // a flag given beside the preset wins
  // Progress: each stage up to its total, with an ETA.
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(views (\d+)/\1 \(100%\).*ETA)"))) << r.out;
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(trees (\d+)/\1 \(100%\).*ETA)"))) << r.out;
  // quick: the library's quick configuration at the first of --radii.
  const fs::path quick = out / "quick.ihf";
  r = run(kTrain, {"--model",      data("object_mm.ply"),
                   "--units",      "mm",
                   "--out",        quick.string(),
                   "--preset",     "quick",
                   "--radii",      "0.8",
                   "--level",      "0",
                   "--trees",      "1",
                   "--tree-depth", "6",
                   "--solver",     "least_squares",
                   "--r-max",      "farthest"});
  ASSERT_EQ(r.rc, 0) << r.out;
  model = IhfModel::load(quick.string());
  EXPECT_EQ(model->options.hocp.solver, WeightSolver::LeastSquares) << "the flag takes the header's name";
  EXPECT_EQ(model->options.hocp.r_max, RMaxMode::FarthestMember);
  const IhfTrainingOptions q = IhfTrainingOptions::quick(0.8);
  EXPECT_EQ(model->options.N, q.N);
  EXPECT_EQ(model->options.hocp.d, q.hocp.d);
  EXPECT_EQ(model->options.scales, q.scales);
  EXPECT_EQ(model->options.views.radii, std::vector<double>{0.8});
  r = run(kTrain, with(trainArgs(out / "x.ihf"), {{"--preset", "fast"}}));
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--preset must be quick, default or paper"), std::string::npos) << r.out;
}

TEST(CheckSensor, FindsItsScanInTheDataFolderWhereverItRuns)
{
  // The default scan is DATA/pcl_milk/..., DATA being --data, $HOCP_DATA or the build's
  // data folder: not a path relative to the working directory.
  const std::string expected = (kData / "pcl_milk" / "milk_cartoon_all_small_clorox.pcd").string();
  AppRun r =
      run("/bin/sh", {"-c", "cd / && " + apptest::quote(kCheckSensor) + " --data " + apptest::quote(kData.string())});
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("--pcd '" + expected + "'"), std::string::npos) << r.out;
  r = run("/usr/bin/env", {"HOCP_DATA=" + kData.string(), kCheckSensor});
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("--pcd '" + expected + "'"), std::string::npos) << r.out;
  // --help says what it is for.
  r = run(kCheckSensor, {"--help"});
  EXPECT_NE(r.out.find("Checks the Kinect v1 sensor model"), std::string::npos) << r.out;
}

TEST(CheckSensor, BadScansGiveClearErrors)
{
  // It writes nothing; the table checks the exit and the message.
  const fs::path none = kData / "out" / "check_sensor_writes_nothing";
  expectRefusals(kCheckSensor,
                 {
                     {{"--pcd", data("no_such.pcd")}, {"--pcd '" + data("no_such.pcd") + "'", "no such file"}},
                     {{"--pcd", data("foreign.pcd")}, {"--pcd '" + data("foreign.pcd") + "'", "not a PCD file"}},
                     {{"--pcd", data("empty.pcd")}, {"--pcd '" + data("empty.pcd") + "'", "holds no points"}},
                     {{"--pcd", data("unorganized.pcd")}, {data("unorganized.pcd") + "' is not an organized 640x480"}},
                     {{"--pcd", data("scene_mm.pcd")}, {data("scene_mm.pcd") + "'", "millimetres given as metres"}},
                     {{"--seed", "x"}, {"--seed: 'x' is not a whole number"}},
                 },
                 none);
}

TEST(Bench, OverlaysForTheFirstTargetsOfEachMethod)
{
  const fs::path out = outDir("bench");
  const AppRun r = run(kBench, {"--dataset", (kData / "bop").string(), "--out", out.string(), "--methods",
                                "icp,pcl-ppf+icp", "--overlays", "1"});
  ASSERT_EQ(r.rc, 0) << r.out;
  for (const char* f : {"summary.json", "summary.md", "pr_curves.png", "command.txt", "icp.csv", "pcl-ppf+icp.csv"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(out / "overlays"))
    names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  ASSERT_EQ(names, (std::vector<std::string>{"icp_scene1_im0_obj1.png", "pcl-ppf+icp_scene1_im0_obj1.png"}));
  expectPng(out / "overlays" / names[0], 640, 480);

  // Without --overlays: the same results files and no overlays folder.
  const fs::path plain = outDir("bench_plain");
  const AppRun p = run(kBench, {"--dataset", (kData / "bop").string(), "--out", plain.string(), "--methods", "icp"});
  ASSERT_EQ(p.rc, 0) << p.out;
  EXPECT_TRUE(fs::exists(plain / "summary.json"));
  EXPECT_FALSE(fs::exists(plain / "overlays"));
}

} // namespace

int main(int argc, char** argv)
{
  if (argc == 3 && std::string(argv[1]) == "--make-data") {
    try {
      return makeData(argv[2]);
    }
    catch (const std::exception& e) {
      std::fprintf(stderr, "test_apps --make-data: %s\n", e.what());
      return 1;
    }
  }
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}

// hocp_detect on the generated scene: the instances printed, written as JSON and as a BOP
// CSV with the same poses, an overlay; its arguments checked before any work.
TEST(DetectApp, WritesTheInstancesItPrintsAndChecksItsArguments)
{
  const fs::path out = outDir("detect");
  fs::create_directories(out);
  const Args scene{"--forest", data("forest.ihf"), "--depth", data("depth.png"), "--camera", data("camera.json")};
  // The fixture's forest is tiny: a threshold of 0 returns whatever it finds.
  AppRun r = run(kDetect, with(scene, {{"--min-confidence", "0"},
                                       {"--json", (out / "d.json").string()},
                                       {"--bop-csv", (out / "d.csv").string()},
                                       {"--scene-id", "7"},
                                       {"--im-id", "3"},
                                       {"--overlay", (out / "d.png").string()}}));
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto j = nlohmann::json::parse(readFile(out / "d.json"));
  const auto& inst = j.at("instances");
  ASSERT_GE(inst.size(), 1u) << r.out;
  EXPECT_NE(r.out.find(std::to_string(inst.size()) + " instance(s) of 1 object(s)"), std::string::npos) << r.out;
  // One CSV line per instance, scene 7 image 3 object 1, translation in millimetres.
  std::istringstream csv(readFile(out / "d.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "scene_id,im_id,obj_id,score,R,t,time");
  std::size_t lines = 0;
  while (std::getline(csv, line)) {
    EXPECT_EQ(line.rfind("7,3,1,", 0), 0u) << line;
    if (lines == 0) { // fields: scene, image, object, score, R, t, time
      std::vector<std::string> fields;
      std::istringstream f(line);
      for (std::string field; std::getline(f, field, ',');)
        fields.push_back(field);
      ASSERT_EQ(fields.size(), 7u) << line;
      EXPECT_NEAR(std::stod(fields[5]), inst[0].at("pose")[0][3].get<double>() * 1e3, 1e-3) << line;
    }
    ++lines;
  }
  EXPECT_EQ(lines, inst.size());
  const cv::Mat overlay = cv::imread((out / "d.png").string());
  EXPECT_EQ(overlay.cols, 640);
  // The output is never replaced without --overwrite, and nothing is done then.
  r = run(kDetect, with(scene, {{"--json", (out / "d.json").string()}}));
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("exists (use --overwrite"), std::string::npos) << r.out;
  // One way to give the objects; the dataset flags go with --dataset; a missing forest.
  r = run(kDetect, with(scene, {{"--forests", kData.string()}}));
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("one of the two"), std::string::npos) << r.out;
  r = run(kDetect, with(scene, {{"--out", (out / "x").string()}}));
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--out goes with --dataset"), std::string::npos) << r.out;
  r = run(kDetect, {"--forest", data("no_such.ihf"), "--depth", data("depth.png"), "--camera", data("camera.json")});
  EXPECT_NE(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("no_such.ihf"), std::string::npos) << r.out;
  r = run(kDetect, with(scene, {{"--calibration", data("camera.json")}}));
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("not a score calibration"), std::string::npos) << r.out;
}
