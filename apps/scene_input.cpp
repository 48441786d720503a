#include "scene_input.h"

#include "inputs.h"

#include <hocp/eval/bop.h>
#include <hocp/eval/metrics.h>
#include <hocp/render/pcl_conversions.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

namespace hocp::apps {

namespace fs = std::filesystem;

namespace {

std::string lowerExtension(const std::string& path)
{
  std::string e = fs::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

/** Median distance (pixels) between the pixel of each valid point and where K projects it. */
double reprojectionError(const std::vector<Eigen::Vector3f>& points, int width, const Intrinsics& K)
{
  std::vector<double> e;
  const std::size_t step = std::max<std::size_t>(1, points.size() / 20000);
  for (std::size_t i = 0; i < points.size(); i += step) {
    const Eigen::Vector3f& p = points[i];
    if (!std::isfinite(p.z()))
      continue;
    const Eigen::Vector2d uv = K.project(p.cast<double>());
    const double col = double(i % std::size_t(width)) + K.pixel_center;
    const double row = double(i / std::size_t(width)) + K.pixel_center;
    e.push_back(std::hypot(uv.x() - col, uv.y() - row));
  }
  return e.empty() ? 0 : eval::median(std::move(e));
}

/** The cloud's camera: --camera in the pixel convention its points fit, else fitted. */
Intrinsics cloudCamera(const std::string& path, const std::string& camera, const std::vector<Eigen::Vector3f>& points,
                       int w, int h)
{
  if (camera.empty())
    return fitIntrinsics(points, w, h);
  Intrinsics K0 = readCameraArg(camera, w, h, 0.0), K5 = K0;
  K5.pixel_center = 0.5;
  const double e0 = reprojectionError(points, w, K0), e5 = reprojectionError(points, w, K5);
  const Intrinsics K = e0 <= e5 ? K0 : K5;
  if (std::min(e0, e5) <= 1.0)
    return K;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "scene '%s': the intrinsics (fx %.1f, fy %.1f, cx %.1f, cy %.1f) put its points %.1f pixels from "
                "their pixels",
                path.c_str(), K.fx, K.fy, K.cx, K.cy, std::min(e0, e5));
  std::string why = buf;
  try {
    const Intrinsics f = fitIntrinsics(points, w, h);
    std::snprintf(buf, sizeof buf, "; its points fit --camera %.2f,%.2f,%.2f,%.2f", f.fx, f.fy, f.cx, f.cy);
    why += buf;
  }
  catch (const Error&) {
    // too few points to suggest intrinsics: the error says what does not fit
  }
  throw Error(why);
}

SceneInput readCloudScene(const cli::CommandLine& args)
{
  const std::string path = args.str("--scene");
  requireFile("scene", path);
  if (lowerExtension(path) != ".pcd")
    throw Error("scene '" + path + "': --scene takes an organized .pcd (use --depth for a depth PNG)");
  const std::string units = args.str("--scene-units", "m");
  if (units != "m" && units != "mm")
    throw std::invalid_argument("--scene-units must be m or mm");
  // The guarded loader: PCL's own can crash on a file that is not a PCD.
  const auto cloud = loadPcdXyz(path, "scene");
  if (cloud.height <= 1 || cloud.width <= 1 || !cloud.isOrganized())
    throw Error("scene '" + path + "' is not organized (" + std::to_string(cloud.width) + " x " +
                std::to_string(cloud.height) +
                " points): an image-shaped cloud (e.g. a Kinect capture) is needed so that the box selects pixels");
  const float scale = units == "mm" ? 1e-3f : 1.f;
  const int w = int(cloud.width), h = int(cloud.height);
  SceneInput s;
  s.depth = DepthImage(w, h, 0.f);
  s.points.resize(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && p.z > 0) {
      s.points[i] = Eigen::Vector3f(p.x, p.y, p.z) * scale;
      s.depth.data[i] = s.points[i].z();
    }
    else
      s.points[i].setConstant(std::numeric_limits<float>::quiet_NaN());
  }
  const double mz = medianValidDepth(s.depth);
  if (mz == 0)
    throw Error("scene '" + path + "' has no valid point (every z is NaN or <= 0)");
  try {
    checkDepthUnits(mz, "scene '" + path + "' (--scene-units " + units + ")");
  }
  catch (const Error& e) {
    throw Error(std::string(e.what()) + (mz > 20         ? ". Pass --scene-units mm to convert it"
                                         : units == "mm" ? ". Drop --scene-units mm if it is in metres"
                                                         : ""));
  }
  s.K = cloudCamera(path, args.str("--camera"), s.points, w, h);
  return s;
}

SceneInput readDepthScene(const cli::CommandLine& args)
{
  const std::string path = args.str("--depth");
  requireFile("depth image", path);
  if (!args.has("--camera"))
    throw std::invalid_argument("--depth needs --camera (camera.json or fx,fy,cx,cy)");
  const double scale = args.num("--depth-scale", 1.0);
  if (!(scale > 0))
    throw std::invalid_argument("--depth-scale must be a positive number (PNG value * S = millimetres)");
  SceneInput s;
  s.depth = bop::readDepthPng(path, scale);
  s.K = readCameraArg(args.str("--camera"), s.depth.width, s.depth.height);
  const double mz = medianValidDepth(s.depth);
  if (mz == 0)
    throw Error("depth image '" + path + "' has no depth (every pixel is 0)");
  checkDepthUnits(mz, "depth image '" + path + "' with --depth-scale " + args.str("--depth-scale", "1") +
                          " (PNG value * scale = millimetres)");
  return s;
}

} // namespace

void declareSceneFlags(cli::CommandLine& cl)
{
  cl.text("scene", "S.pcd", "organized point cloud in the camera frame (e.g. a Kinect capture)")
      .text("scene-units", "m|mm", "lengths in the PCD (default m; a median depth over 20 is refused)")
      .text("depth", "D.png", "16-bit depth PNG (value * --depth-scale = millimetres)")
      .number("depth-scale", "S",
              "PNG value * S = millimetres (default 1, as in BOP; depth whose median is beyond 20 m or nearer than "
              "5 cm is refused as the wrong unit)")
      .text("camera", "CAM",
            "BOP camera.json or fx,fy,cx,cy; required with --depth; with --scene optional (fitted to the points)");
}

SceneInput readSceneArgs(const cli::CommandLine& args)
{
  if (args.has("--scene") == args.has("--depth"))
    throw std::invalid_argument("give the scene as --scene S.pcd or as --depth D.png --camera CAM (one of them)");
  return args.has("--scene") ? readCloudScene(args) : readDepthScene(args);
}

void requireFile(const std::string& what, const std::string& path)
{
  if (!fs::exists(path))
    throw Error(what + " '" + path + "' does not exist");
  if (fs::is_directory(path))
    throw Error(what + " '" + path + "' is a folder, not a file");
}

void checkOutputFiles(const std::vector<std::string>& paths, bool overwrite)
{
  for (const auto& p : paths) {
    if (p.empty())
      continue;
    if (fs::exists(p) && !overwrite)
      throw std::invalid_argument("'" + p + "' exists (use --overwrite to replace it)");
    const auto dir = fs::path(p).parent_path();
    if (!dir.empty() && !fs::is_directory(dir))
      throw std::invalid_argument("'" + p + "': no folder '" + dir.string() + "'");
  }
}

} // namespace hocp::apps
