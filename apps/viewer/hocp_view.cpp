// hocp_view: shows a registration the way one debugs it, in a PCLVisualizer seen from the
// depth sensor: the scene, the model at the hypothesis of every iteration, the ground
// truth, and the clutter the iterations removed. --screenshot renders off-screen to a PNG.
#include "../scene_input.h"
#include "view_colours.h"
#include "view_inputs.h"

#include <hocp/eval/bop.h>
#include <hocp/core/stopwatch.h>
#include <hocp/eval/targets.h>
#include <hocp/features/ibs.h>
#include <hocp/registration/ihf.h>
#include <hocp/core/atomic_file.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/visualization/pcl_visualizer.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <vtkCamera.h>
#include <vtkImageData.h>
#include <vtkMapper.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkRendererCollection.h>
#include <vtkSmartPointer.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkWindowToImageFilter.h>

#include <X11/Xlib.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <random>

namespace {

using namespace hocp;

void declareFlags(hocp::cli::CommandLine& cl)
{
  cl.section("the scene").text("forest", "F.ihf", "the object's forest (hocp_train)");
  hocp::apps::declareSceneFlags(cl);
  cl.numbers("box", "x,y,w,h", "coarse 2D box of the object (pixels)")
      .text("gt", "POSE", std::string("the ground truth, ") + hocp::apps::kPoseArgHelp)
      .text("gt-units", "m|mm|auto", hocp::apps::kPoseUnitsHelp)
      .flag("demo", "generated object and scene (--seed, default 2) and a quick forest trained on the spot (about a "
                    "minute); shows the truth")
      .integer("seed", "N", "the --demo scene's seed (default 2)")
      .section("registration")
      .integer("iterations", "K", "refinement iterations (default 5)")
      .text("ihf-options", "k=v,...", "other inference options, e.g. stride=6,silhouette_mask=1 (keys below)")
      .section("output")
      .text("screenshot", "OUT.png",
            "render off-screen into OUT.png and exit (no window; needs an X display, e.g. xvfb-run -a hocp_view ...)")
      .text("size", "WxH", "window or screenshot size (default 800x600)")
      .flag("overwrite", "replace an existing screenshot")
      .flag("allow-unusual-scale", "show a crop whose depth or size is off by a factor of ten or more from what "
                                   "the forest was trained for (refused otherwise)")
      .epilogue("--ihf-options keys, with their defaults: " + hocp::ihfOptionsString(hocp::IhfOptions{}));
}

// Colours (0-255, view_colours.h). The test reads them back from the screenshot.
constexpr const std::uint8_t* kOutput = apps::kViewOutput.data();
constexpr const std::uint8_t* kTruth = apps::kViewTruth.data();

struct Scene {
  std::vector<Eigen::Vector3f> points; ///< organized K.width x K.height, NaN = no depth
  Intrinsics K;
  std::optional<DepthImage> depth; ///< when read from a depth image
};

struct Inputs {
  std::shared_ptr<const IhfModel> model;
  Scene scene;
  Box box;
  std::optional<Pose> gt;
};

/** The X display the window needs, checked up front: VTK aborts on a bad one. */
void checkDisplay()
{
  const char* name = std::getenv("DISPLAY");
  if (!name || !*name)
    throw Error("no X display (DISPLAY is not set): run under xvfb-run -a for --screenshot on a "
                "machine without a screen");
  Display* d = XOpenDisplay(nullptr);
  if (!d)
    throw Error(std::string("cannot open the X display '") + name + "'");
  XCloseDisplay(d);
}

Inputs demoInputs(std::uint64_t seed)
{
  Inputs in;
  const Mesh object = makeDemoObject();
  ClutteredSceneOptions so;
  so.seed = seed;
  const auto scene = makeClutteredScene(object, so);
  std::printf("demo: generated object and scene seed %llu (object %.0f%% visible); training a quick forest...\n",
              (unsigned long long)seed, 100 * scene->visible_fraction);
  std::fflush(stdout);
  const auto t0 = StageClock::now();
  in.model = trainIhf(object, IhfTrainingOptions::quick(so.camera_distance));
  std::printf("demo: trained in %.1f s\n", secondsSince(t0));
  in.scene.K = scene->K;
  in.scene.depth = scene->depth;
  in.scene.points = depthToPoints(scene->depth, scene->K);
  // The coarse box a detector would give, as hocp_demo and the benchmark make it.
  in.box = eval::coarseBox(scene->object_box, seed, 0, 0, 0).clipped(scene->K.width, scene->K.height);
  in.gt = scene->object_pose;
  return in;
}

/** Area-uniform samples of a mesh surface (model frame); its vertices if it has no faces. */
std::vector<Eigen::Vector3f> surfaceSamples(const Mesh& m, std::size_t n, std::uint32_t seed)
{
  std::vector<double> cum;
  double total = 0;
  for (const auto& t : m.triangles) {
    total += 0.5 * double((m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).norm());
    cum.push_back(total);
  }
  if (!(total > 0))
    return m.vertices;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Eigen::Vector3f> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto k =
        std::min<std::size_t>(std::lower_bound(cum.begin(), cum.end(), u(rng) * total) - cum.begin(), cum.size() - 1);
    const auto& t = m.triangles[k];
    float a = float(u(rng)), b = float(u(rng));
    if (a + b > 1) {
      a = 1 - a;
      b = 1 - b;
    }
    out.push_back(m.vertices[t[0]] + a * (m.vertices[t[1]] - m.vertices[t[0]]) +
                  b * (m.vertices[t[2]] - m.vertices[t[0]]));
  }
  return out;
}

/** n points of the object (model frame): surface samples of its mesh, or a random subset
 *  of its points when the forest was trained from a point cloud. */
std::vector<Eigen::Vector3f> modelSamples(const IhfModel& model, std::size_t n, std::uint32_t seed)
{
  if (!model.fromCloud())
    return surfaceSamples(model.mesh, n, seed);
  std::vector<Eigen::Vector3f> pts = model.cloud.points;
  if (pts.size() > n) {
    std::mt19937 rng(seed);
    std::shuffle(pts.begin(), pts.end(), rng);
    pts.resize(n);
  }
  return pts;
}

pcl::PointCloud<pcl::PointXYZRGB>::Ptr placed(const std::vector<Eigen::Vector3f>& model, const Pose& pose,
                                              const std::uint8_t rgb[3])
{
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
  const Eigen::Affine3f T = pose.cast<float>();
  for (const auto& p : model) {
    const Eigen::Vector3f q = T * p;
    cloud->push_back(pcl::PointXYZRGB(q.x(), q.y(), q.z(), rgb[0], rgb[1], rgb[2]));
  }
  return cloud;
}

void addCloud(pcl::visualization::PCLVisualizer& viewer, const pcl::PointCloud<pcl::PointXYZRGB>::Ptr& cloud,
              const std::string& id, int point_size)
{
  if (cloud->empty())
    return;
  pcl::visualization::PointCloudColorHandlerRGBField<pcl::PointXYZRGB> rgb(cloud);
  viewer.addPointCloud<pcl::PointXYZRGB>(cloud, rgb, id);
  viewer.setPointCloudRenderingProperties(pcl::visualization::PCL_VISUALIZER_POINT_SIZE, point_size, id);
}

/** The depth camera's view: pinhole at the origin looking along +z, image y down. The
 *  image fills the window scaled by min(W / width, H / height), centred, so that a pixel
 *  (u, v) of the depth image lands at (W/2 + s (u + pc - width/2), H/2 + s (v + pc - height/2))
 *  with pc = K.pixel_center: the screenshot looks like the depth image. */
void placeSensorCamera(pcl::visualization::PCLVisualizer& viewer, const Intrinsics& K, int W, int H)
{
  const double s = std::min(double(W) / K.width, double(H) / K.height);
  vtkRenderer* ren = viewer.getRendererCollection()->GetFirstRenderer();
  vtkCamera* cam = ren->GetActiveCamera();
  cam->SetPosition(0, 0, 0);
  cam->SetFocalPoint(0, 0, 1);
  cam->SetViewUp(0, -1, 0);
  cam->SetUseHorizontalViewAngle(0);
  cam->SetViewAngle(2 * std::atan(H / s / 2 / K.fy) * 180 / M_PI);
  cam->SetUseExplicitAspectRatio(true); // fx may differ from fy
  cam->SetExplicitAspectRatio(double(W) / H * K.fy / K.fx);
  // Principal point offset from the image centre (continuous coordinates), in window
  // pixels; VTK's window centre moves the optical axis to minus that centre, y up.
  const double dx = (K.cx - (K.width / 2.0 + K.pixel_center - 0.5)) * s;
  const double dy = (K.cy - (K.height / 2.0 + K.pixel_center - 0.5)) * s;
  cam->SetWindowCenter(-2 * dx / W, 2 * dy / H);
  ren->ResetCameraClippingRange();
}

cv::Mat grab(vtkRenderWindow* win)
{
  auto filter = vtkSmartPointer<vtkWindowToImageFilter>::New();
  filter->SetInput(win);
  filter->SetInputBufferTypeToRGB();
  filter->ReadFrontBufferOff();
  filter->Update();
  vtkImageData* img = filter->GetOutput();
  int dims[3];
  img->GetDimensions(dims);
  if (img->GetNumberOfScalarComponents() != 3 || img->GetScalarType() != VTK_UNSIGNED_CHAR)
    throw Error("unexpected screenshot buffer from VTK");
  const auto* p = static_cast<const std::uint8_t*>(img->GetScalarPointer());
  cv::Mat bgr(dims[1], dims[0], CV_8UC3);
  for (int y = 0; y < dims[1]; ++y) // VTK's rows start at the bottom
    for (int x = 0; x < dims[0]; ++x) {
      const std::uint8_t* q = p + 3 * (std::size_t(dims[1] - 1 - y) * dims[0] + x);
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(q[2], q[1], q[0]);
    }
  return bgr;
}

double angleDeg(const Pose& a, const Pose& b)
{
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180 / M_PI;
}

} // namespace

int main(int argc, char** argv)
{
  using namespace hocp;
  return cli::run("hocp_view", [&] {
    cli::CommandLine args("hocp_view",
                          "usage: hocp_view --forest F.ihf (--depth D.png --camera CAM | --scene S.pcd) --box x,y,w,h "
                          "[options]\n"
                          "       hocp_view --demo [--seed N] [options]\n"
                          "Registers the object as hocp_register does and shows it from the depth sensor: the scene "
                          "(grey, brighter is nearer), the clutter the iterations removed from the box (magenta), the "
                          "model at every iteration's pose (dim to bright orange), the output pose (green, larger "
                          "points) and the ground truth (blue).");
    declareFlags(args);
    if (!args.parse(argc, argv))
      return 0;
    // Every argument is checked before the (slow) registration and the window.
    const bool demo = args.has("--demo");
    if (demo) {
      for (const char* k : {"--forest", "--depth", "--camera", "--scene", "--box", "--depth-scale"})
        if (args.has(k))
          throw std::invalid_argument(std::string("--demo makes its own scene: drop ") + k);
    }
    else {
      args.required("--forest");
      if (args.has("--depth") == args.has("--scene"))
        throw std::invalid_argument("give the scene as either --depth D.png --camera CAM or --scene S.pcd");
      if (args.has("--depth") && !args.has("--camera"))
        throw std::invalid_argument("--depth needs --camera");
      if (args.has("--seed"))
        throw std::invalid_argument("--seed is for --demo");
    }
    const auto [W, H] = apps::parseSize("--size", args.str("--size", "800x600"));
    const std::string shot = args.str("--screenshot");
    if (!shot.empty()) {
      const std::filesystem::path p(shot);
      if (p.extension() != ".png" && p.extension() != ".PNG")
        throw std::invalid_argument("--screenshot '" + shot + "' must end in .png");
      if (std::filesystem::exists(p) && !args.has("--overwrite"))
        throw std::invalid_argument("'" + shot + "' exists (use --overwrite to replace it)");
      const auto dir = p.parent_path();
      if (!dir.empty() && !std::filesystem::is_directory(dir))
        throw std::invalid_argument("--screenshot '" + shot + "': no folder '" + dir.string() + "'");
    }
    IhfOptions io;
    setIhfOptions(io, args.str("--ihf-options"));
    io.iterations = int(args.integer("--iterations", io.iterations));
    if (io.iterations < 0 || io.iterations > 100)
      throw std::invalid_argument("--iterations must be 0..100");
    std::optional<Pose> gt;
    if (args.has("--gt"))
      gt = apps::parsePoseArg("--gt", args.str("--gt"), args.str("--gt-units", "auto"));
    Box box;
    if (!demo) {
      const auto b = args.list("--box", {});
      if (b.size() != 4 || b[2] < 1 || b[3] < 1)
        throw std::invalid_argument("--box takes x,y,w,h with w, h >= 1");
      for (double v : b)
        if (v != std::floor(v) || std::abs(v) > 1e6)
          throw std::invalid_argument("--box takes whole pixels x,y,w,h");
      box = Box{int(b[0]), int(b[1]), int(b[2]), int(b[3])};
    }
    const double depth_scale = args.num("--depth-scale", 1.0);
    if (!(depth_scale > 0) || !std::isfinite(depth_scale))
      throw std::invalid_argument("--depth-scale must be a positive number (PNG value * S = millimetres)");
    const long long seed = args.integer("--seed", 2);
    if (seed < 0)
      throw std::invalid_argument("--seed takes a whole number >= 0");
    checkDisplay();

    Inputs in;
    if (demo)
      in = demoInputs(std::uint64_t(seed));
    else {
      in.model = IhfModel::load(args.str("--forest"));
      in.box = box;
      apps::SceneInput scene = apps::readSceneArgs(args);
      in.scene.K = scene.K;
      if (scene.fromCloud())
        in.scene.points = std::move(scene.points);
      else {
        in.scene.points = depthToPoints(scene.depth, scene.K);
        in.scene.depth = std::move(scene.depth);
      }
      if (in.box.clipped(in.scene.K.width, in.scene.K.height).empty())
        throw Error("--box " + args.str("--box") + " lies outside the " + std::to_string(in.scene.K.width) + "x" +
                    std::to_string(in.scene.K.height) + " scene");
    }
    if (gt)
      in.gt = gt;
    const Intrinsics& K = in.scene.K;

    const IhfEstimator estimator(in.model, io);
    const IhfResult r = in.scene.depth
                            ? estimator.estimate(*in.scene.depth, K, in.box)
                            : estimator.estimate(PointsView::of(in.scene.points, K.width, K.height), K, in.box);
    if (!r.warning.empty()) {
      if (!args.has("--allow-unusual-scale"))
        throw Error(r.warning + " (--allow-unusual-scale shows it anyway)");
      std::fprintf(stderr, "hocp_view: warning: %s\n", r.warning.c_str());
    }
    if (!r.ok) {
      std::fprintf(stderr, "hocp_view: no pose: %s\n", r.error.c_str());
      return 1;
    }
    const std::size_t out = r.output_iteration;
    const Eigen::Vector3d c = in.model->info.centre;
    for (std::size_t k = 0; k < r.iterations.size(); ++k) {
      const auto& it = r.iterations[k];
      const Eigen::Vector3d t = it.pose.translation() * 1e3;
      std::printf("k=%zu: t = [%.1f %.1f %.1f] mm, score %.4f, %zu pixels", k, t.x(), t.y(), t.z(), it.score,
                  it.pixels);
      if (in.gt) // centre distance: the model frame's origin may lie far from the object
        std::printf(", centre %.1f mm / %.1f deg from the truth", (it.pose * c - *in.gt * c).norm() * 1e3,
                    angleDeg(it.pose, *in.gt));
      std::printf("%s\n", k == out ? " (output)" : "");
    }
    if (in.gt) { // to check a box against the truth
      const Box truth = hocp::projectedBox(modelSamples(*in.model, 5000, 4), *in.gt, K);
      if (!truth.empty())
        std::printf("the truth projects into the box %d,%d,%d,%d (x,y,w,h)\n", truth.x, truth.y, truth.width,
                    truth.height);
    }

    // The scene, grey by depth (nearer is brighter); the removed clutter of the box in magenta.
    const Box box_c = in.box.clipped(K.width, K.height);
    float zmin = 1e9f, zmax = 0;
    for (const auto& p : in.scene.points)
      if (std::isfinite(p.z())) {
        zmin = std::min(zmin, p.z());
        zmax = std::max(zmax, p.z());
      }
    const bool has_kept = r.kept.width == box_c.width && r.kept.height == box_c.height;
    auto scene_cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
    auto removed_cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
    for (int y = 0; y < K.height; ++y)
      for (int x = 0; x < K.width; ++x) {
        const Eigen::Vector3f& p = in.scene.points[std::size_t(y) * K.width + x];
        if (!std::isfinite(p.z()))
          continue;
        const auto v = std::uint8_t(230 - 170 * (p.z() - zmin) / std::max(1e-6f, zmax - zmin));
        const bool in_box = x >= box_c.x && y >= box_c.y && x < box_c.x + box_c.width && y < box_c.y + box_c.height;
        if (in_box && has_kept && !r.kept(x - box_c.x, y - box_c.y))
          removed_cloud->push_back(pcl::PointXYZRGB(p.x(), p.y(), p.z(), v, 0, v));
        else
          scene_cloud->push_back(pcl::PointXYZRGB(p.x(), p.y(), p.z(), v, v, v));
      }

    const bool offscreen = !shot.empty();
    pcl::visualization::PCLVisualizer viewer("hocp_view", !offscreen);
    if (offscreen)
      viewer.getRenderWindow()->SetOffScreenRendering(1);
    viewer.setSize(W, H);
    viewer.setShowFPS(false);
    viewer.setBackgroundColor(0, 0, 0);
    // Points cover the gaps of the image scaled up; the model is drawn larger so that it
    // stays visible where it lies on the scene surface.
    const double scale = std::min(double(W) / K.width, double(H) / K.height);
    const int scene_size = std::max(2, int(std::ceil(scale)));
    addCloud(viewer, scene_cloud, "scene", scene_size);
    addCloud(viewer, removed_cloud, "removed", scene_size);
    // The legend, top left, on a dark backdrop so that it reads over a bright scene.
    const int fs = std::max(10, H / 40);
    int line = 0;
    vtkRenderer* ren = viewer.getRendererCollection()->GetFirstRenderer();
    auto legend = [&](const std::string& text, const std::uint8_t rgb[3]) {
      ++line;
      auto actor = vtkSmartPointer<vtkTextActor>::New();
      actor->SetInput(text.c_str());
      actor->SetDisplayPosition(8, H - 6 - line * (fs + 4));
      vtkTextProperty* tp = actor->GetTextProperty();
      tp->SetFontSize(fs);
      tp->SetColor(rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0);
      tp->SetBackgroundColor(0, 0, 0);
      tp->SetBackgroundOpacity(0.7);
      ren->AddActor2D(actor);
    };
    const std::uint8_t grey[3] = {200, 200, 200}, magenta[3] = {230, 0, 230};
    legend("scene (nearer = brighter)", grey);
    legend("removed clutter: " + std::to_string(removed_cloud->size()) + " points", magenta);
    // The model poses as sparse surface samples, so that what lies under them shows:
    // about one point of side `size` per 2 x 2 of their projected area.
    auto samples = [&](const Pose& pose, int size, std::uint32_t seed) {
      const double z = std::max(0.05, (pose * in.model->info.centre).z());
      const double d_px = in.model->info.diameter * K.fy * scale / z;
      const double n = std::clamp(0.25 * d_px * d_px / (size * size), 300.0, 50000.0);
      return modelSamples(*in.model, std::size_t(n), seed);
    };
    if (in.gt) {
      addCloud(viewer, placed(samples(*in.gt, scene_size, 2), *in.gt, kTruth), "truth", scene_size);
      legend("ground truth", kTruth);
    }
    const std::size_t n_it = r.iterations.size();
    for (std::size_t k = 0; k < n_it; ++k) {
      if (k == out)
        continue;
      const apps::ViewColour colour = apps::iterationColour(k, out, n_it); // dim to bright
      const std::uint8_t* rgb = colour.data();
      addCloud(viewer, placed(samples(r.iterations[k].pose, scene_size, 1), r.iterations[k].pose, rgb),
               "k" + std::to_string(k), scene_size);
      legend("k=" + std::to_string(k), rgb);
    }
    // Drawn last and with larger points: the output pose.
    addCloud(viewer, placed(samples(r.pose, scene_size + 1, 3), r.pose, kOutput), "output", scene_size + 1);
    char label[64];
    std::snprintf(label, sizeof label, "k=%zu output, score %.3f", out, r.score);
    legend(label, kOutput);
    placeSensorCamera(viewer, K, W, H);
    // The output and the truth lie on the scene surface they explain, where depth ties
    // would hide half of them: let them win over surfaces up to a tenth (the truth: a
    // twentieth) of the diameter in front of them, ADD's tolerance, by a depth offset.
    // VTK offsets point depth by units of 1/65000 of the depth buffer, and
    // d(depth)/dz = f n / ((f - n) z^2) for the clipping range n..f.
    vtkMapper::SetResolveCoincidentTopologyToPolygonOffset();
    auto pullForward = [&](const std::string& id, const Pose& pose, double margin) {
      double n = 0, f = 0;
      ren->GetActiveCamera()->GetClippingRange(n, f);
      const double z = std::max(n, (pose * in.model->info.centre).z());
      const double units = 65000 * f * n * margin * in.model->info.diameter / ((f - n) * z * z);
      auto it = viewer.getCloudActorMap()->find(id);
      if (it != viewer.getCloudActorMap()->end() && std::isfinite(units))
        it->second.actor->GetMapper()->SetRelativeCoincidentTopologyPointOffsetParameter(-units);
    };
    pullForward("output", r.pose, 0.1);
    if (in.gt)
      pullForward("truth", *in.gt, 0.05);

    if (!offscreen) {
      std::printf("window: the sensor's view; mouse to turn, q to quit, h for PCLVisualizer's keys\n");
      std::fflush(stdout);
      viewer.spin();
      return 0;
    }
    // The first frame after the window is set up can come out empty: render twice.
    vtkRenderWindow* win = viewer.getRenderWindow();
    win->Render();
    win->Render();
    const cv::Mat img = grab(win);
    if (img.cols != W || img.rows != H)
      throw Error("the screenshot came out " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                  " instead of " + std::to_string(W) + "x" + std::to_string(H));
    std::vector<std::uint8_t> png;
    if (!cv::imencode(".png", img, png))
      throw Error("cannot encode the screenshot as PNG");
    writeStringAtomically(shot, std::string(png.begin(), png.end()));
    std::printf("screenshot: %s (%dx%d)\n", shot.c_str(), W, H);
    return 0;
  });
}
