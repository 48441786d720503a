// hocp_compare: every registration method that can run on one user's scene and model, side
// by side: pose, score, time and (with a ground truth) ADD, plus overlays. The methods are
// the benchmark's (eval/method.h, ihf_methods.h): nothing is re-implemented here.
#include "cli.h"
#include <hocp/eval/ihf_methods.h>
#include "inputs.h"
#include "overlay.h"

#include <hocp/eval/bop.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/method.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/pcl_conversions.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace hocp;

namespace {

const char* kUsage =
    "usage: hocp_compare (--scene S.pcd | --depth D.png --camera CAM) --model M --box x,y,w,h [options]\n"
    "  --scene S.pcd        organized point cloud (x y z in metres, e.g. a Kinect capture)\n"
    "  --scene-units m|mm   lengths in the PCD (default m; a median depth over 20 is refused)\n"
    "  --depth D.png        16-bit depth PNG (value * --depth-scale = millimetres, default 1)\n"
    "  --camera CAM         BOP camera.json or fx,fy,cx,cy; required with --depth; with --scene\n"
    "                       default fx=fy=525, cx=319.5, cy=239.5 (PCL's Kinect, scaled to the size)\n"
    "  --model M            mesh (PLY, OBJ, STL) or point cloud (PCD, or a PLY without faces)\n"
    "  --units mm|m|auto    lengths in the model file (default auto: more than 10 across = mm)\n"
    "  --symmetric          score with ADI instead of ADD\n"
    "  --box x,y,w,h        coarse 2D box of the object in the image (pixels)\n"
    "  --forest F.ihf       a forest trained on the model: adds ihf-k0, ihf, ihf+icp\n"
    "  --ihf-options k=v,.. inference options of the ihf methods (hocp::setIhfOption)\n"
    "  --gt R00,R01,...,R22,tx,ty,tz   ground truth, model to camera (row-major R, t)\n"
    "  --gt-file FILE       the ground truth as a 4x4 matrix (16 numbers, row-major)\n"
    "  --gt-units mm|m|auto translation units of the ground truth (default auto: |t| > 20 = mm)\n"
    "  --methods a,b,...    default: icp,pcl-ppf,pcl-ppf+icp,cv-ppf,fpfh-sac+icp and, with\n"
    "                       --forest, ihf-k0,ihf,ihf+icp\n"
    "  --out DIR            overlays: DIR/<method>.png (ground truth white) and DIR/all.png\n"
    "  --overwrite          replace existing overlays\n";

std::string lowerExtension(const std::string& path)
{
  std::string e = fs::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

std::string fixed(double v, int decimals)
{
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

void requireFile(const std::string& what, const std::string& path)
{
  if (!fs::exists(path))
    throw Error(what + " '" + path + "' does not exist");
  if (fs::is_directory(path))
    throw Error(what + " '" + path + "' is a folder, not a file");
}

// ---------------------------------------------------------------------------------------------
// The scene: a depth image and K, plus the crop the methods share.

struct SceneData {
  DepthImage depth;
  Intrinsics K;
  pcl::PointCloud<pcl::PointXYZ>::Ptr organized; ///< the PCD's points (null for a PNG)
};

/** Median distance (pixels) between the pixel of each valid point and where K projects it. */
double reprojectionError(const pcl::PointCloud<pcl::PointXYZ>& cloud, const Intrinsics& K)
{
  std::vector<double> e;
  const std::size_t step = std::max<std::size_t>(1, cloud.size() / 20000);
  for (std::size_t i = 0; i < cloud.size(); i += step) {
    const auto& p = cloud[i];
    if (!std::isfinite(p.z) || !(p.z > 0))
      continue;
    const Eigen::Vector2d uv = K.project(Eigen::Vector3d(p.x, p.y, p.z));
    const double col = double(i % cloud.width) + K.pixel_center, row = double(i / cloud.width) + K.pixel_center;
    e.push_back(std::hypot(uv.x() - col, uv.y() - row));
  }
  return e.empty() ? 0 : eval::median(e);
}

SceneData loadPcdScene(const cli::Args& args)
{
  const std::string path = args.str("--scene");
  requireFile("scene", path);
  if (lowerExtension(path) != ".pcd")
    throw Error("scene '" + path + "': --scene takes an organized .pcd (use --depth for a depth PNG)");
  // The guarded loader: PCL's own can crash on a file that is not a PCD.
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>(loadPcdXyz(path, "scene"));
  if (cloud->height <= 1 || !cloud->isOrganized())
    throw Error("scene '" + path + "' is not organized (" + std::to_string(cloud->width) + " x " +
                std::to_string(cloud->height) +
                " points): hocp_compare needs an image-shaped cloud (e.g. a Kinect capture) so that the box "
                "selects pixels");
  const std::string units = args.str("--scene-units", "m");
  if (units != "m" && units != "mm")
    throw std::invalid_argument("--scene-units must be m or mm");
  const float scale = units == "mm" ? 1e-3f : 1.f;
  SceneData s;
  const int w = int(cloud->width), h = int(cloud->height);
  s.depth = DepthImage(w, h, 0.f);
  for (auto& p : cloud->points) {
    p.x *= scale;
    p.y *= scale;
    p.z *= scale;
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const auto& p = (*cloud)(x, y);
      if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && p.z > 0)
        s.depth(x, y) = p.z;
    }
  const double mz = medianValidDepth(s.depth);
  if (mz == 0)
    throw Error("scene '" + path + "' has no valid point (every z is NaN or <= 0)");
  try {
    checkDepthUnits(mz, "scene '" + path + "' (--scene-units " + units + ")");
  }
  catch (const Error& e) {
    throw Error(std::string(e.what()) + (mz > 20 ? ". Pass --scene-units mm to convert it"
                                                 : units == "mm" ? ". Drop --scene-units mm if it is in metres" : ""));
  }
  if (args.has("--camera"))
    s.K = apps::readCameraArg(args.str("--camera"), w, h);
  else {
    s.K.fx = s.K.fy = 525.0 * w / 640.0;
    s.K.cx = (w - 1) / 2.0;
    s.K.cy = (h - 1) / 2.0;
    s.K.width = w;
    s.K.height = h;
  }
  // A cloud's points sit on their pixels under PCL's convention (pixel centre 0) or BOP's
  // (0.5): take whichever fits, and refuse intrinsics that fit neither.
  Intrinsics K0 = s.K, K5 = s.K;
  K0.pixel_center = 0;
  K5.pixel_center = 0.5;
  const double e0 = reprojectionError(*cloud, K0), e5 = reprojectionError(*cloud, K5);
  s.K = e0 <= e5 ? K0 : K5;
  if (std::min(e0, e5) > 1.0) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "scene '%s': the intrinsics (fx %.1f, fy %.1f, cx %.1f, cy %.1f) put its points %.1f pixels "
                  "from their pixels",
                  path.c_str(), s.K.fx, s.K.fy, s.K.cx, s.K.cy, std::min(e0, e5));
    std::string why = buf;
    std::vector<Eigen::Vector3f> points(cloud->size());
    for (std::size_t i = 0; i < cloud->size(); ++i)
      points[i] = (*cloud)[i].getVector3fMap();
    try {
      const Intrinsics f = fitIntrinsics(points, int(cloud->width), int(cloud->height));
      std::snprintf(buf, sizeof buf, "; its points fit --camera %.2f,%.2f,%.2f,%.2f", f.fx, f.fy, f.cx, f.cy);
      why += buf;
    }
    catch (const Error&) {
      // too few points to suggest intrinsics: the error says what does not fit
    }
    throw Error(why);
  }
  s.organized = cloud;
  return s;
}

SceneData loadPngScene(const cli::Args& args)
{
  const std::string path = args.str("--depth");
  requireFile("depth image", path);
  if (!args.has("--camera"))
    throw std::invalid_argument("--depth needs --camera (camera.json or fx,fy,cx,cy)");
  SceneData s;
  const double scale = args.num("--depth-scale", 1.0);
  if (!(scale > 0))
    throw std::invalid_argument("--depth-scale must be positive");
  s.depth = bop::readDepthPng(path, scale);
  s.K = apps::readCameraArg(args.str("--camera"), s.depth.width, s.depth.height);
  const double mz = medianValidDepth(s.depth);
  if (mz == 0)
    throw Error("depth image '" + path + "' has no depth (every pixel is 0)");
  checkDepthUnits(mz, "depth image '" + path + "' with --depth-scale " + args.str("--depth-scale", "1") +
                          " (PNG value * scale = millimetres)");
  return s;
}

// ---------------------------------------------------------------------------------------------
// The model: a mesh, or a point cloud with estimated normals.

bool plyHasFaces(const std::string& path)
{
  std::ifstream f(path, std::ios::binary);
  std::string line;
  while (std::getline(f, line)) {
    if (!line.empty() && line.back() == '\r')
      line.pop_back();
    if (line == "end_header")
      break;
    std::istringstream ss(line);
    std::string a, b;
    long n = 0;
    if (ss >> a >> b >> n && a == "element" && b == "face" && n > 0)
      return true;
  }
  return false;
}

eval::ObjectModel loadCloudModel(const std::string& path, LengthUnit unit, bool symmetric)
{
  PointCloudModel cloud = loadPointCloudModel(path, unit);
  if (cloud.name.empty())
    cloud.name = fs::path(path).stem().string();
  apps::checkModelUnitsArg(cloud.diameter(), "model '" + path + "'");
  return eval::makeObjectModel(1, cloud, symmetric);
}

eval::ObjectModel loadModel(const std::string& path, LengthUnit unit, bool symmetric)
{
  requireFile("model", path);
  const std::string ext = lowerExtension(path);
  if (ext == ".pcd" || (ext == ".ply" && !plyHasFaces(path)))
    return loadCloudModel(path, unit, symmetric);
  Mesh mesh = loadMesh(path, unit);
  const double d = mesh.diameter();
  apps::checkModelUnitsArg(d, "model '" + path + "'");
  return eval::makeObjectModel(1, std::move(mesh), d, symmetric);
}

// ---------------------------------------------------------------------------------------------
// The ground truth.

std::vector<double> readNumbers(const std::string& path)
{
  requireFile("ground-truth file", path);
  std::ifstream f(path);
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::replace_if(text.begin(), text.end(), [](char c) { return c == ',' || c == ';' || c == '[' || c == ']'; }, ' ');
  std::istringstream ss(text);
  std::vector<double> v;
  for (std::string tok; ss >> tok;)
    v.push_back(cli::Args::parseNumber("--gt-file '" + path + "'", tok));
  return v;
}

Pose parseGroundTruth(const cli::Args& args)
{
  std::vector<double> v;
  std::string what;
  if (args.has("--gt") && args.has("--gt-file"))
    throw std::invalid_argument("give --gt or --gt-file, not both");
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  if (args.has("--gt")) {
    what = "--gt";
    v = args.list("--gt", {});
    if (v.size() != 12)
      throw std::invalid_argument("--gt takes 12 numbers R00,...,R22,tx,ty,tz (got " + std::to_string(v.size()) + ")");
    R << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
    t << v[9], v[10], v[11];
  }
  else {
    what = "--gt-file '" + args.str("--gt-file") + "'";
    v = readNumbers(args.str("--gt-file"));
    if (v.size() != 16)
      throw Error(what + ": expected a 4x4 matrix (16 numbers), found " + std::to_string(v.size()));
    if (std::abs(v[12]) > 1e-6 || std::abs(v[13]) > 1e-6 || std::abs(v[14]) > 1e-6 || std::abs(v[15] - 1) > 1e-6)
      throw Error(what + ": the last row of the 4x4 matrix must be 0 0 0 1");
    R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    t << v[3], v[7], v[11];
  }
  if (!R.allFinite() || !t.allFinite())
    throw Error(what + ": not finite");
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orth > 1e-3 || R.determinant() < 0)
    throw Error(what + ": R is not a rotation (R^T R differs from I by " + std::to_string(orth) +
                ", det " + std::to_string(R.determinant()) + ")");
  const std::string units = args.str("--gt-units", "auto");
  if (units != "mm" && units != "m" && units != "auto")
    throw std::invalid_argument("--gt-units must be mm, m or auto");
  if (units == "m" && t.norm() > 20)
    throw Error(what + ": t is " + fixed(t.norm(), 1) + " m from the camera with --gt-units m: it is probably "
                "millimetres (give --gt-units mm or auto)");
  const bool mm = units == "mm" || (units == "auto" && t.norm() > 20);
  if (mm)
    t *= 1e-3;
  if (units == "mm" && t.norm() < 0.05)
    throw Error(what + ": t is " + fixed(t.norm() * 1e3, 2) + " mm from the camera with --gt-units mm: it is "
                "probably metres (give --gt-units m or auto)");
  Pose gt = Pose::Identity();
  gt.linear() = Eigen::Quaterniond(R).normalized().toRotationMatrix(); // re-orthonormalised
  gt.translation() = t;
  return gt;
}

// ---------------------------------------------------------------------------------------------

Box parseBox(const cli::Args& args, const Intrinsics& K)
{
  const auto b = args.list("--box", {});
  if (b.size() != 4)
    throw std::invalid_argument("--box takes x,y,w,h");
  for (double x : b)
    if (x != std::floor(x) || std::abs(x) > 1e6)
      throw std::invalid_argument("--box takes whole pixels x,y,w,h");
  const Box box{int(b[0]), int(b[1]), int(b[2]), int(b[3])};
  const std::string given = std::to_string(box.x) + "," + std::to_string(box.y) + "," + std::to_string(box.width) +
                            "," + std::to_string(box.height);
  if (box.empty())
    throw Error("--box " + given + " is empty (width and height must be positive)");
  const Box c = box.clipped(K.width, K.height);
  if (c.empty())
    throw Error("--box " + given + " lies outside the " + std::to_string(K.width) + "x" +
                std::to_string(K.height) + " image");
  if (c.x != box.x || c.y != box.y || c.width != box.width || c.height != box.height)
    std::printf("note: --box %s clipped to the image: %d,%d,%d,%d\n", given.c_str(), c.x, c.y, c.width, c.height);
  return c;
}

int run(const cli::Args& args)
{
  // Inputs, cheapest checks first.
  if (args.has("--scene") == args.has("--depth"))
    throw std::invalid_argument("give the scene as --scene S.pcd or as --depth D.png --camera CAM (one of them)");
  if (!args.has("--model"))
    throw std::invalid_argument("--model is required");
  if (!args.has("--box"))
    throw std::invalid_argument("--box is required");
  const std::string out = args.str("--out");
  const bool has_forest = args.has("--forest");
  std::vector<std::string> methods = cli::Args::splitList(args.str("--methods"));
  if (methods.empty()) {
    methods = {"icp", "pcl-ppf", "pcl-ppf+icp", "cv-ppf", "fpfh-sac+icp"};
    if (has_forest)
      methods.insert(methods.end(), {"ihf-k0", "ihf", "ihf+icp"});
  }
  for (std::size_t i = 0; i < methods.size(); ++i)
    if (std::count(methods.begin(), methods.end(), methods[i]) > 1)
      throw std::invalid_argument("--methods: '" + methods[i] + "' given twice");
  for (const auto& m : methods)
    if (m.rfind("ihf", 0) == 0 && !has_forest)
      throw std::invalid_argument("--methods: " + m + " needs --forest");

  // Outputs: refuse to replace anything before any work.
  std::vector<std::string> outputs;
  if (!out.empty()) {
    if (fs::exists(out) && !fs::is_directory(out))
      throw Error("--out: '" + out + "' exists and is not a folder");
    for (const auto& m : methods)
      outputs.push_back((fs::path(out) / (m + ".png")).string());
    outputs.push_back((fs::path(out) / "all.png").string());
    for (const auto& o : outputs)
      if (fs::exists(o) && !args.has("--overwrite"))
        throw Error("'" + o + "' exists (use --overwrite to replace it)");
  }

  const SceneData scene = args.has("--scene") ? loadPcdScene(args) : loadPngScene(args);
  const Box box = parseBox(args, scene.K);
  const std::optional<Pose> gt =
      args.has("--gt") || args.has("--gt-file") ? std::optional<Pose>(parseGroundTruth(args)) : std::nullopt;
  const eval::ObjectModel model =
      loadModel(args.str("--model"), apps::parseUnitsArg(args.str("--units", "auto")), args.has("--symmetric"));

  // Methods: unknown names fail here, before any training.
  IhfOptions io;
  setIhfOptions(io, args.str("--ihf-options"));
  auto forests = std::make_shared<eval::ForestSource>();
  if (has_forest) {
    const std::string fp = args.str("--forest");
    requireFile("forest", fp);
    auto forest = IhfModel::load(fp);
    const double ratio = forest->info.diameter / model.diameter;
    if (!(ratio > 0.8 && ratio < 1.25))
      std::printf("warning: the forest's object is %.0f mm across, the model %.0f mm: another object or other "
                  "units?\n",
                  forest->info.diameter * 1e3, model.diameter * 1e3);
    forests->add(model.obj_id, forest);
  }
  eval::registerIhfMethods(forests, io);
  std::vector<std::unique_ptr<eval::RegistrationMethod>> instances;
  for (const auto& m : methods)
    instances.push_back(eval::createMethod(m));

  // The crop every method shares: the scene's own points inside the box.
  pcl::PointCloud<pcl::PointXYZ>::Ptr crop;
  if (scene.organized) {
    crop = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    for (int y = box.y; y < box.y + box.height; ++y)
      for (int x = box.x; x < box.x + box.width; ++x)
        if (scene.depth(x, y) > 0)
          crop->push_back((*scene.organized)(x, y));
  }
  else
    crop = depthToCloud(scene.depth, scene.K, box);
  if (crop->size() < 30)
    throw Error("the box " + std::to_string(box.x) + "," + std::to_string(box.y) + "," +
                std::to_string(box.width) + "," + std::to_string(box.height) + " holds only " +
                std::to_string(crop->size()) + " depth points: not enough to register an object");

  std::printf("hocp_compare: scene %dx%d (median depth %.3f m), box %d,%d %dx%d with %zu points;\n"
              "model '%s': %zu points, diameter %.1f mm%s\n",
              scene.K.width, scene.K.height, medianValidDepth(scene.depth), box.x, box.y, box.width, box.height,
              crop->size(), model.mesh.name.c_str(), model.cloud->size(), model.diameter * 1e3,
              model.mesh.triangles.empty() ? " (point cloud)" : "");
  if (gt) {
    const Eigen::Vector3d c = *gt * model.mesh.bounds().center().cast<double>();
    const Eigen::Vector2d uv = scene.K.project(c);
    if (!(uv.x() >= box.x && uv.x() <= box.x + box.width && uv.y() >= box.y && uv.y() <= box.y + box.height))
      std::printf("warning: the ground truth puts the object's centre at pixel %.0f,%.0f, outside the box: "
                  "check its units and that R is model to camera\n",
                  uv.x(), uv.y());
  }
  std::fflush(stdout);

  eval::ModelPoints eval_points([&] {
    std::vector<Eigen::Vector3f> p;
    for (const auto& q : model.cloud->points)
      p.emplace_back(q.x, q.y, q.z);
    return p;
  }());
  const char* add_name = model.symmetric ? "ADI" : "ADD";

  struct Row {
    std::string name;
    double prep = 0;
    eval::MethodResult r;
    double error = std::numeric_limits<double>::infinity();
  };
  std::vector<Row> rows;
  for (std::size_t i = 0; i < methods.size(); ++i) {
    Row row;
    row.name = methods[i];
    try {
      row.prep = instances[i]->prepare(model);
      eval::MethodInput in;
      in.depth = &scene.depth;
      in.K = scene.K;
      in.box = box;
      in.crop = crop;
      in.model = &model;
      row.r = instances[i]->estimate(in);
    }
    catch (const std::exception& e) {
      row.r.ok = false;
      row.r.error = std::string("preparing: ") + e.what();
    }
    if (row.r.ok && gt)
      row.error = eval_points.error(*gt, row.r.pose, model.symmetric);
    rows.push_back(std::move(row));
  }

  // The table.
  std::printf("\n%-14s %-3s %8s %8s %8s %-24s %8s %-21s", "method", "ok", "score", "prep s", "time ms",
              "t [mm]", "rot deg", "axis");
  if (gt)
    std::printf(" %9s %8s %7s", (std::string(add_name) + " mm").c_str(), "/diam", "@0.10");
  std::printf("\n");
  for (const auto& row : rows) {
    std::printf("%-14s %-3s ", row.name.c_str(), row.r.ok ? "yes" : "no");
    if (!row.r.ok) {
      std::printf("%8s %8.2f %8.1f  failed: %s\n", "-", row.prep, row.r.seconds * 1e3, row.r.error.c_str());
      continue;
    }
    const Eigen::Vector3d t = row.r.pose.translation() * 1e3;
    const Eigen::AngleAxisd aa(row.r.pose.linear());
    const std::string ts = fixed(t.x(), 1) + "," + fixed(t.y(), 1) + "," + fixed(t.z(), 1);
    const std::string ax = fixed(aa.axis().x(), 3) + "," + fixed(aa.axis().y(), 3) + "," + fixed(aa.axis().z(), 3);
    std::printf("%8.4f %8.2f %8.1f %-24s %8.2f %-21s", row.r.score, row.prep, row.r.seconds * 1e3, ts.c_str(),
                aa.angle() * 180 / M_PI, ax.c_str());
    if (gt)
      std::printf(" %9.1f %8.3f %7s", row.error * 1e3, row.error / model.diameter,
                  eval::isCorrect(row.error, model.diameter, 0.10) ? "yes" : "no");
    std::printf("\n");
  }
  std::printf("\nt, rot: model to camera (x_cam = R x_model + t), R as an angle about an axis.\n");
  if (gt)
    std::printf("%s: mean distance of the model's points under the estimate and the ground truth;"
                " @0.10: %s <= 0.10 x diameter (%.1f mm).\n",
                add_name, add_name, 0.1 * model.diameter * 1e3);

  // Overlays.
  if (!out.empty()) {
    fs::create_directories(out);
    const auto silhouette = apps::objectSilhouette(model.mesh, scene.K);
    apps::Overlay all;
    all.box = box;
    all.ground_truth = gt;
    all.title = "hocp_compare: " + std::to_string(rows.size()) + " methods" + (gt ? ", ground truth white" : "");
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const Row& row = rows[i];
      apps::Overlay one;
      one.box = box;
      one.ground_truth = gt;
      std::string title = row.name + ": ";
      if (!row.r.ok)
        title += "failed: " + row.r.error;
      else {
        const apps::OverlayPose p{row.r.pose, row.name, apps::overlayColour(i), 2};
        one.poses.push_back(p);
        all.poses.push_back(p);
        if (gt)
          title += std::string(add_name) + " " + fixed(row.error * 1e3, 1) + " mm (" +
                   fixed(row.error / model.diameter, 3) + " diam), ";
        title += "score " + fixed(row.r.score, 3) + ", " + fixed(row.r.seconds * 1e3, 0) + " ms";
      }
      one.title = title;
      apps::writeOverlayPng(outputs[i], scene.depth, scene.K, silhouette, one);
    }
    apps::writeOverlayPng(outputs.back(), scene.depth, scene.K, silhouette, all);
    std::printf("overlays: %s/{<method>,all}.png\n", out.c_str());
  }
  return 0;
}

} // namespace

int main(int argc, char** argv)
{
  try {
    const cli::Args args(argc, argv,
                         {"--scene", "--scene-units", "--depth", "--camera", "--depth-scale", "--model", "--units",
                          "--box", "--forest", "--ihf-options", "--gt", "--gt-file", "--gt-units", "--methods",
                          "--out"},
                         {"--overwrite", "--symmetric", "--help", "-h"});
    if (args.has("--help") || args.has("-h")) {
      std::printf("%s", kUsage);
      return 0;
    }
    return run(args);
  }
  catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "hocp_compare: %s\n%s", e.what(), kUsage);
    return 2;
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "hocp_compare: %s\n", e.what());
    return 1;
  }
}
