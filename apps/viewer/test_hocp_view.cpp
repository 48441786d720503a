// hocp_view end to end (run under xvfb-run by ctest): a generated cluttered scene written
// as a depth PNG + camera.json and as an organized PCD, a quick forest trained on the
// generated object; hocp_view's screenshots are read back and checked where the object
// is known to project, and its refusals (existing output, bad arguments) are checked.
#include "app_test_util.h"
#include "view_colours.h"

#include <hocp/eval/bop.h>
#include <hocp/eval/targets.h>
#include <hocp/registration/ihf.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include <pcl/io/pcd_io.h>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

using namespace hocp;
namespace fs = std::filesystem;

namespace {

const std::string kView = HOCP_VIEW_EXE;

struct Outcome {
  int code = -1;
  std::string err;
};

std::string quoted(const std::string& s) { return "'" + s + "'"; }

std::string readAll(const std::string& path)
{
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

std::string boxArg(const Box& b)
{
  return " --box " + std::to_string(b.x) + "," + std::to_string(b.y) + "," + std::to_string(b.width) + "," +
         std::to_string(b.height);
}

/** One way of giving hocp_view the scene: its arguments and where the object is in it. */
struct SceneInput {
  std::string args; ///< --forest, the scene and --box
  Intrinsics K;     ///< of the image hocp_view sees
  Box object_box;   ///< the object's full silhouette in that image
  Box box;          ///< the coarse box given to hocp_view
};

// The scene of hocp_demo's default (seed 2: 57% visible behind an occluder) and its files.
struct Data {
  fs::path dir;
  std::unique_ptr<ClutteredScene> scene;
  std::string forest, gt;
  /// A depth PNG + camera.json of the image cropped to its lower right part, so that the
  /// object is off-centre and the principal point too (a mirrored or shifted view fails).
  SceneInput depth;
  SceneInput pcd; ///< the whole image as an organized PCD, intrinsics fitted by hocp_view
};

const fs::path* g_data_dir = nullptr;

void writeText(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

/** The bad inputs of the refusal table, each wrong in one way, next to the good ones:
 *  scenes (no points, NaN only, JSON named .pcd, millimetres, all-zero depth, metres stored
 *  as millimetres), cameras (cut short, no cx and cy, fx -1, cx 1e9), forests (JSON, half a
 *  file, one byte flipped, format version 2). */
void writeBadInputs(const Data& d, const DepthImage& depth, const Intrinsics& K)
{
  const fs::path& dir = d.dir;
  writeText(dir / "empty.pcd", "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                               "WIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n");
  pcl::PointCloud<pcl::PointXYZ> nan(64, 48, pcl::PointXYZ(NAN, NAN, NAN));
  nan.is_dense = false;
  pcl::io::savePCDFileBinary((dir / "nan.pcd").string(), nan);
  writeText(dir / "foreign.pcd", "{\"fx\": 572.4, \"points\": [1, 2, 3]}\n");
  auto mm = depthToCloud(d.scene->depth, d.scene->K);
  for (auto& p : mm->points)
    p.getVector3fMap() *= 1e3f;
  pcl::io::savePCDFileBinary((dir / "scene_mm.pcd").string(), *mm);
  pcl::io::savePCDFileBinary((dir / "unorganized.pcd").string(),
                             *depthToCloud(d.scene->depth, d.scene->K, d.scene->object_box));
  bop::writeDepthPng((dir / "zero.png").string(), DepthImage(depth.width, depth.height, 0.f));
  DepthImage metres = depth;
  for (float& z : metres.data)
    z *= 1e-3f; // written as round(z in metres) millimetres
  bop::writeDepthPng((dir / "m_as_mm.png").string(), metres);
  auto camera = [&](double fx, double cx) {
    std::ostringstream s;
    s.precision(10);
    s << "{\"fx\": " << fx << ", \"fy\": " << K.fy << ", \"cx\": " << cx << ", \"cy\": " << K.cy
      << ", \"width\": " << K.width << ", \"height\": " << K.height << "}\n";
    return s.str();
  };
  writeText(dir / "camera_fx_neg.json", camera(-1, K.cx));
  writeText(dir / "camera_cx_huge.json", camera(K.fx, 1e9));
  writeText(dir / "camera_malformed.json", "{\"fx\": 572.4, \"fy\": ");
  writeText(dir / "camera_nokeys.json", "{\"fx\": 572.4, \"fy\": 573.6}");
  hocp::apptest::writeDamagedForests(dir, readAll((dir / "demo.ihf").string()));
}

const Data& data()
{
  static const std::unique_ptr<Data> d = [] {
    auto d = std::make_unique<Data>();
    d->dir = fs::temp_directory_path() / ("hocp_view_test_" + std::to_string(::getpid()));
    fs::remove_all(d->dir);
    fs::create_directories(d->dir);
    const Mesh object = makeDemoObject();
    ClutteredSceneOptions so;
    so.seed = 2;
    d->scene = makeClutteredScene(object, so);
    const ClutteredScene& s = *d->scene;
    const Box box = eval::coarseBox(s.object_box, so.seed, 0, 0, 0).clipped(s.K.width, s.K.height);
    // The quick configuration made smaller still (as test_pcl_registration's): one good
    // pose is all this test needs.
    IhfTrainingOptions to = IhfTrainingOptions::quick(so.camera_distance);
    to.views.rolls_deg = {-20, 0, 20};
    to.scales = {1.0, 1.41};
    to.patches_per_view = 30;
    to.forest.max_depth = 16;
    to.forest.templates = 10;
    to.forest.thresholds = 15;
    d->forest = "--forest " + quoted((d->dir / "demo.ihf").string());
    trainIhf(object, to)->save((d->dir / "demo.ihf").string());

    const int ox = 200, oy = 120; // the crop's top-left pixel
    Intrinsics Kc = s.K;
    Kc.width -= ox;
    Kc.height -= oy;
    Kc.cx -= ox;
    Kc.cy -= oy;
    DepthImage crop(Kc.width, Kc.height);
    for (int y = 0; y < Kc.height; ++y)
      for (int x = 0; x < Kc.width; ++x)
        crop(x, y) = s.depth(x + ox, y + oy);
    bop::writeDepthPng((d->dir / "depth.png").string(), crop);
    std::ofstream((d->dir / "camera.json").string())
        << "{\"fx\": " << Kc.fx << ", \"fy\": " << Kc.fy << ", \"cx\": " << Kc.cx << ", \"cy\": " << Kc.cy
        << ", \"width\": " << Kc.width << ", \"height\": " << Kc.height << ", \"depth_scale\": 1.0}\n";
    auto shifted = [&](Box b) {
      b.x -= ox;
      b.y -= oy;
      return b;
    };
    d->depth.K = Kc;
    d->depth.object_box = shifted(s.object_box);
    d->depth.box = shifted(box);
    d->depth.args = d->forest + " --depth " + quoted((d->dir / "depth.png").string()) + " --camera " +
                    quoted((d->dir / "camera.json").string()) + boxArg(d->depth.box);

    pcl::io::savePCDFileBinary((d->dir / "scene.pcd").string(), *depthToCloud(s.depth, s.K));
    d->pcd.K = s.K;
    d->pcd.object_box = s.object_box;
    d->pcd.box = box;
    d->pcd.args = d->forest + " --scene " + quoted((d->dir / "scene.pcd").string()) + boxArg(box);

    writeBadInputs(*d, crop, Kc);

    std::ostringstream gt;
    gt.precision(9);
    const Eigen::Matrix3d R = s.object_pose.linear();
    const Eigen::Vector3d t = s.object_pose.translation();
    for (int i = 0; i < 9; ++i)
      gt << R(i / 3, i % 3) << ",";
    gt << t.x() << "," << t.y() << "," << t.z();
    d->gt = gt.str();
    return d;
  }();
  g_data_dir = &d->dir;
  return *d;
}

/** Runs hocp_view with the arguments (already quoted where needed); `env` prefixes the
 *  command (e.g. "env -u DISPLAY"). */
Outcome view(const std::string& arguments, const std::string& env = {})
{
  const std::string log = (data().dir / "stderr.txt").string();
  const std::string cmd =
      env + (env.empty() ? "" : " ") + quoted(kView) + " " + arguments + " > /dev/null 2> " + quoted(log);
  const int status = std::system(cmd.c_str());
  Outcome r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = readAll(log);
  return r;
}

// Pixel classes of the screenshot, by hocp_view's colours (grey scene, green output,
// blue truth, magenta removed clutter).
bool isOutput(const cv::Vec3b& p) { return p[1] > 200 && p[2] < 80 && p[0] < 80; }
bool isTruth(const cv::Vec3b& p) { return p[0] > 200 && p[2] < 90 && p[1] > 70 && p[1] < 150; }
bool isScene(const cv::Vec3b& p) { return p[0] > 40 && std::abs(p[0] - p[1]) < 8 && std::abs(p[1] - p[2]) < 8; }
bool isRemoved(const cv::Vec3b& p) { return p[2] > 40 && p[1] < 10 && std::abs(p[0] - p[2]) < 8; }

cv::Vec3b bgr(const hocp::apps::ViewColour& c) { return cv::Vec3b(c[2], c[1], c[0]); }

// Every iteration gets its own colour, none that the screenshot's reader takes for the
// output, the truth, the scene or removed clutter, wherever the output iteration is.
TEST(HocpView, EveryIterationHasItsOwnColourWhereverTheOutputIs)
{
  ASSERT_TRUE(isOutput(bgr(hocp::apps::kViewOutput)));
  ASSERT_TRUE(isTruth(bgr(hocp::apps::kViewTruth)));
  for (std::size_t n = 1; n <= 8; ++n)
    for (std::size_t out = 0; out < n; ++out) {
      std::vector<cv::Vec3b> seen;
      for (std::size_t k = 0; k < n; ++k) {
        if (k == out)
          continue;
        const cv::Vec3b c = bgr(hocp::apps::iterationColour(k, out, n));
        EXPECT_FALSE(isOutput(c) || isTruth(c) || isScene(c) || isRemoved(c))
            << "k = " << k << " of " << n << ", output " << out << ": " << c;
        for (const cv::Vec3b& other : seen)
          EXPECT_NE(c, other) << "k = " << k << " of " << n << ", output " << out;
        if (!seen.empty()) // dim to bright in the order of the iterations
          EXPECT_GT(int(c[2]) + c[1], int(seen.back()[2]) + seen.back()[1]);
        seen.push_back(c);
      }
    }
}

/** An image box in screenshot pixels: the image scaled by s = min(W/w, H/h), centred. */
cv::Rect toScreenshot(const Box& b, const Intrinsics& K, const cv::Size& size, double margin)
{
  const double s = std::min(double(size.width) / K.width, double(size.height) / K.height);
  const double mx = margin * b.width, my = margin * b.height;
  const double x0 = size.width / 2.0 + s * (b.x - mx - K.width / 2.0);
  const double y0 = size.height / 2.0 + s * (b.y - my - K.height / 2.0);
  return cv::Rect(int(x0), int(y0), int(s * (b.width + 2 * mx)), int(s * (b.height + 2 * my))) &
         cv::Rect(0, 0, size.width, size.height);
}

struct Counts {
  long inside = 0, outside = 0;
  double inside_area = 1, outside_area = 1;
  double contrast() const { return (inside / inside_area) / std::max(1e-9, outside / outside_area); }
};

template <typename Pred>
Counts count(const cv::Mat& img, const cv::Rect& r, Pred pred)
{
  Counts c;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      if (pred(img.at<cv::Vec3b>(y, x)))
        ++(r.contains({x, y}) ? c.inside : c.outside);
  c.inside_area = std::max(1.0, double(r.area()));
  c.outside_area = std::max(1.0, double(img.total()) - r.area());
  return c;
}

/** The checks every screenshot of the scene must pass. */
void checkScreenshot(const std::string& path, const cv::Size& size, const SceneInput& in)
{
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty()) << path;
  ASSERT_EQ(img.cols, size.width);
  ASSERT_EQ(img.rows, size.height);
  const Intrinsics& K = in.K;
  // Where the object projects (its full silhouette's box), with a little slack.
  const cv::Rect object = toScreenshot(in.object_box, K, img.size(), 0.15);
  const Counts out = count(img, object, isOutput);
  // The output pose is drawn over the object: hundreds of pixels there, and far denser there
  // than anywhere else (the legend's text is the only other green).
  EXPECT_GT(out.inside, 0.05 * object.area()) << "output pixels inside " << object << ": " << out.inside;
  EXPECT_GT(out.contrast(), 20) << out.inside << " inside, " << out.outside << " outside";
  const Counts truth = count(img, object, isTruth);
  EXPECT_GT(truth.inside, 0.01 * object.area()) << truth.inside;
  EXPECT_GT(truth.contrast(), 20) << truth.inside << " inside, " << truth.outside << " outside";
  // The scene covers most of the view (table, distractors).
  const Counts scene = count(img, object, isScene);
  EXPECT_GT(scene.inside + scene.outside, 0.3 * img.total());
  // Clutter was removed inside the box only.
  const cv::Rect box = toScreenshot(in.box, K, img.size(), 0.02);
  const Counts removed = count(img, box, isRemoved);
  EXPECT_GT(removed.inside, 0.02 * box.area()) << removed.inside;
  EXPECT_GT(removed.contrast(), 20) << removed.inside << " inside, " << removed.outside << " outside";
}

// The scratch folder goes when every test passed (kept for a look otherwise).
struct Cleanup : ::testing::Environment {
  void TearDown() override
  {
    if (g_data_dir && ::testing::UnitTest::GetInstance()->Passed())
      fs::remove_all(*g_data_dir);
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new Cleanup);

} // namespace

TEST(HocpView, ScreenshotOfADepthImageShowsTheOutputOnTheObject)
{
  const Data& d = data();
  const std::string shot = (d.dir / "depth_view.png").string();
  const Outcome r = view(d.depth.args + " --gt " + d.gt + " --screenshot " + quoted(shot));
  ASSERT_EQ(r.code, 0) << r.err;
  checkScreenshot(shot, {800, 600}, d.depth); // the default size

  // Without --overwrite an existing file is refused and left as it was.
  const std::string before = readAll(shot);
  const Outcome again = view(d.depth.args + " --screenshot " + quoted(shot));
  EXPECT_EQ(again.code, 2);
  EXPECT_NE(again.err.find("exists"), std::string::npos) << again.err;
  EXPECT_EQ(readAll(shot), before);
  // With it, the file is replaced by a new screenshot (here 400x300).
  const Outcome over = view(d.depth.args + " --size 400x300 --overwrite --screenshot " + quoted(shot));
  ASSERT_EQ(over.code, 0) << over.err;
  const cv::Mat img = cv::imread(shot, cv::IMREAD_COLOR);
  EXPECT_EQ(img.cols, 400);
  EXPECT_EQ(img.rows, 300);
  for (const auto& e : fs::directory_iterator(d.dir)) // no temporary file left behind
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(HocpView, ScreenshotOfAnOrganizedPcdScene)
{
  const Data& d = data();
  // A 4x4 ground-truth file this time, and a window of the image's own size.
  const std::string gt_file = (d.dir / "gt.txt").string();
  {
    std::ofstream f(gt_file);
    f.precision(9);
    f << d.scene->object_pose.matrix() << "\n";
  }
  const std::string shot = (d.dir / "pcd_view.png").string();
  const Outcome r = view(d.pcd.args + " --gt " + quoted(gt_file) + " --size 640x480 --screenshot " + quoted(shot));
  ASSERT_EQ(r.code, 0) << r.err;
  checkScreenshot(shot, {640, 480}, d.pcd);
}

TEST(HocpView, BadInputIsRefusedWithAReasonAndNoOutput)
{
  const Data& d = data();
  const std::string shot = (d.dir / "never.png").string();
  const std::string to = " --screenshot " + quoted(shot);
  const std::string depth = " --depth " + quoted((d.dir / "depth.png").string());
  const std::string camera = " --camera " + quoted((d.dir / "camera.json").string());
  const std::string box = boxArg(d.depth.box);
  auto file = [&](const std::string& name) { return (d.dir / name).string(); };
  auto named = [&](const std::string& name) { return "'" + file(name) + "'"; }; // as messages quote it
  const std::string forest = depth + camera + box + to;                         // all but the forest
  const std::string scene = d.forest + box + to;                                // all but the scene
  struct Case {
    std::string args;
    int code;
    std::vector<std::string> says; ///< all of them appear in the message
  };
  const std::vector<Case> cases = {
      {d.depth.args + " --scene " + quoted((d.dir / "scene.pcd").string()) + to, 2, {"either --depth"}},
      {d.forest + depth + camera + to, 2, {"--box"}},
      {d.forest + depth + box + to, 2, {"--depth needs --camera"}},
      {depth + camera + box + to, 2, {"--forest"}},
      {d.depth.args + " --gt 1,0,0,0,1,0,0,0,1,0,0" + to, 2, {"12 numbers"}},
      {d.depth.args + " --gt 1,0,0,0,2,0,0,0,1,0,0,0.8" + to, 2, {"not a rotation"}},
      {d.depth.args + " --gt 1,0,0,0,1,0,0,0,1,0,0,800 --gt-units m" + to, 2, {"probably millimetres"}},
      {d.depth.args + " --gt " + quoted((d.dir / "camera.json").string()) + to, 2, {"camera.json"}},
      {d.depth.args + " --gt " + quoted((d.dir / "no_gt.txt").string()) + to, 2, {"no file"}},
      {d.depth.args + " --size 10x10" + to, 2, {"--size"}},
      {d.depth.args + " --depth-scale -1" + to, 2, {"--depth-scale"}},
      {d.depth.args + " --screenshot " + quoted((d.dir / "x.jpg").string()), 2, {".png"}},
      {d.depth.args + " --screenshot " + quoted((d.dir / "no/such/dir/x.png").string()), 2, {"no folder"}},
      {"--forest " + quoted((d.dir / "missing.ihf").string()) + depth + camera + box + to, 1, {"missing.ihf"}},
      {d.forest + " --scene " + quoted((d.dir / "camera.json").string()) + box + to, 1, {"camera.json"}},
      {d.forest + depth + " --camera 1,2,3" + box + to, 2, {"fx,fy,cx,cy"}},
      // The camera.json is for the cropped image: the PCD's 640x480 does not match it.
      {d.pcd.args + camera + to, 1, {"images"}},
      {d.depth.args + " --ihf-options nonsense=1" + to, 1, {"nonsense"}},
      {"--demo" + depth + to, 2, {"--demo"}},
      // Scenes.
      {scene + " --scene " + quoted(file("empty.pcd")), 1, {named("empty.pcd"), "holds no points"}},
      {scene + " --scene " + quoted(file("nan.pcd")), 1, {named("nan.pcd"), "no valid point"}},
      {scene + " --scene " + quoted(file("foreign.pcd")), 1, {named("foreign.pcd"), "not a PCD file"}},
      {scene + " --scene " + quoted(file("scene_mm.pcd")), 1, {named("scene_mm.pcd"), "millimetres given as metres"}},
      {scene + " --scene " + quoted(file("unorganized.pcd")), 1, {named("unorganized.pcd"), "is not organized"}},
      {scene + camera + " --depth " + quoted(file("zero.png")), 1, {named("zero.png"), "has no depth"}},
      {scene + camera + " --depth " + quoted(file("m_as_mm.png")),
       1,
       {named("m_as_mm.png"), "nearer than 5 cm", "metres stored where millimetres"}},
      {d.depth.args + " --depth-scale 1000" + to, 1, {named("depth.png"), "--depth-scale 1000", "more than 20 m"}},
      // Boxes.
      {d.forest + depth + camera + " --box 10,10,0,40" + to, 2, {"--box", "w, h >= 1"}},
      {d.forest + depth + camera + " --box 5000,10,40,40" + to, 1, {"--box 5000,10,40,40 lies outside the"}},
      // Cameras.
      {d.forest + depth + box + to + " --camera " + quoted(file("camera_malformed.json")),
       1,
       {named("camera_malformed.json"), "parse error"}},
      {d.forest + depth + box + to + " --camera " + quoted(file("camera_nokeys.json")),
       1,
       {named("camera_nokeys.json"), "'cx' not found"}},
      {d.forest + depth + box + to + " --camera " + quoted(file("camera_fx_neg.json")),
       1,
       {named("camera_fx_neg.json"), "focal lengths must be positive"}},
      {d.forest + depth + box + to + " --camera " + quoted(file("camera_cx_huge.json")),
       1,
       {named("camera_cx_huge.json"), "principal point"}},
      // Forests.
      {forest + " --forest " + quoted(file("foreign.ihf")), 1, {named("foreign.ihf"), "not a HoCP forest file"}},
      {forest + " --forest " + quoted(file("truncated.ihf")), 1, {named("truncated.ihf"), "truncated"}},
      {forest + " --forest " + quoted(file("flipped.ihf")), 1, {named("flipped.ihf"), "checksum mismatch"}},
      {forest + " --forest " + quoted(file("future.ihf")), 1, {named("future.ihf"), "format version 99 is newer"}},
  };
  for (const Case& c : cases) {
    const Outcome r = view(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    for (const auto& says : c.says)
      EXPECT_NE(r.err.find(says), std::string::npos) << "no '" << says << "' for " << c.args << "\n" << r.err;
    EXPECT_FALSE(fs::exists(shot)) << c.args;
  }
  // No X display: a clear reason instead of VTK aborting.
  const Outcome r = view(d.depth.args + to, "env -u DISPLAY");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("xvfb-run"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(shot));
}
