// hocp_register: registers a trained object in one depth image given a coarse 2D box;
// prints the pose (and each iteration's) and can write an overlay PNG.
#include "cli.h"
#include "inputs.h"
#include "overlay.h"

#include <hocp/eval/bop.h>
#include <hocp/registration/ihf.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace {

const char* kUsage =
    "usage: hocp_register --forest F.ihf --depth D.png --camera CAM --box x,y,w,h [options]\n"
    "  --camera CAM          BOP camera.json (fx, fy, cx, cy, width, height) or fx,fy,cx,cy\n"
    "  --box x,y,w,h         coarse 2D box of the object (pixels; w, h >= 1, at least partly in the image)\n"
    "  --depth-scale S       PNG value * S = millimetres (default 1, as in BOP; depth whose median\n"
    "                        is beyond 20 m or nearer than 5 cm is refused as the wrong unit)\n"
    "  --iterations K        refinement iterations (default 5)\n"
    "  --ihf-options k=v,... other inference options, e.g. stride=6,silhouette_mask=1\n"
    "  --overlay OUT.png     depth image with the pose outline of every iteration (legend k0, k1, ...)\n"
    "  --overlay-each PREFIX one overlay per iteration: PREFIX_k0.png, PREFIX_k1.png, ...\n"
    "  --overwrite           replace existing overlays\n";

} // namespace

int main(int argc, char** argv)
{
  using namespace hocp;
  try {
    const cli::Args args(argc, argv,
                         {"--forest", "--depth", "--camera", "--box", "--depth-scale", "--iterations", "--overlay",
                          "--overlay-each", "--ihf-options"},
                         {"--overwrite", "--help", "-h"});
    if (args.has("--help") || args.has("-h")) {
      std::printf("%s", kUsage);
      return 0;
    }
    IhfOptions io;
    setIhfOptions(io, args.str("--ihf-options"));
    io.iterations = int(args.num("--iterations", io.iterations));
    if (io.iterations < 0)
      throw std::invalid_argument("--iterations must be >= 0");
    // Every overlay this run would write, checked before any work.
    const std::string overlay = args.str("--overlay"), each = args.str("--overlay-each");
    std::vector<std::string> outputs;
    if (!overlay.empty())
      outputs.push_back(overlay);
    auto eachPath = [&](std::size_t k) { return each + "_k" + std::to_string(k) + ".png"; };
    if (!each.empty())
      for (int k = 0; k <= io.iterations; ++k)
        outputs.push_back(eachPath(std::size_t(k)));
    for (const auto& o : outputs)
      if (std::filesystem::exists(o) && !args.has("--overwrite"))
        throw std::invalid_argument("'" + o + "' exists (use --overwrite to replace it)");
    // The cheap checks first: the box, then the depth and camera, then the forest.
    const auto b = args.list("--box", {});
    if (b.size() != 4)
      throw std::invalid_argument("--box takes x,y,w,h");
    for (double v : b)
      if (v != std::floor(v) || std::abs(v) > 1e6)
        throw std::invalid_argument("--box takes whole pixels x,y,w,h");
    const Box box{int(b[0]), int(b[1]), int(b[2]), int(b[3])};
    const std::string given = args.str("--box");
    if (box.empty())
      throw std::invalid_argument("--box " + given + " is empty: w and h must be >= 1");
    const double depth_scale = args.num("--depth-scale", 1.0);
    if (!(depth_scale > 0) || !std::isfinite(depth_scale))
      throw std::invalid_argument("--depth-scale must be a positive number (PNG value * S = millimetres)");
    const std::string depth_path = args.required("--depth");
    const DepthImage depth = bop::readDepthPng(depth_path, depth_scale);
    const double median_z = medianValidDepth(depth);
    if (median_z == 0)
      throw Error("depth image '" + depth_path + "' has no depth (every pixel is 0)");
    checkDepthUnits(median_z, "depth image '" + depth_path + "' with --depth-scale " + args.str("--depth-scale", "1") +
                                  " (PNG value * scale = millimetres)");
    const Intrinsics K = apps::readCameraArg(args.required("--camera"), depth.width, depth.height);
    if (box.clipped(depth.width, depth.height).empty())
      throw Error("--box " + given + " lies outside the " + std::to_string(depth.width) + "x" +
                  std::to_string(depth.height) + " depth image '" + depth_path + "'");
    const auto model = IhfModel::load(args.required("--forest"));
    const IhfResult r = IhfEstimator(model, io).estimate(depth, K, box);
    if (!r.ok) {
      std::fprintf(stderr, "hocp_register: no pose: %s\n", r.error.c_str());
      return 1;
    }
    for (std::size_t k = 0; k < r.iterations.size(); ++k) {
      const auto& it = r.iterations[k];
      const Eigen::Vector3d t = it.pose.translation() * 1e3;
      std::printf("iteration %zu: t = [%.1f %.1f %.1f] mm, score %.4f, %zu pixels, %zu patches, %.1f ms"
                  " (features %.1f, forest %.1f, modes %.1f)\n",
                  k, t.x(), t.y(), t.z(), it.score, it.pixels, it.patches, it.seconds * 1e3,
                  it.seconds_features * 1e3, it.seconds_forest * 1e3, it.seconds_modes * 1e3);
    }
    for (std::size_t i = 0; i < r.top.size(); ++i) {
      const auto& h = r.top[i];
      const Eigen::Vector3d t = h.pose.translation() * 1e3;
      const double angle = Eigen::AngleAxisd(h.pose.linear().transpose() * r.pose.linear()).angle();
      std::printf("hypothesis %zu: t = [%.1f %.1f %.1f] mm, %.1f deg from the output, votes %.4f, fit %.3f\n", i,
                  t.x(), t.y(), t.z(), angle * 180 / M_PI, h.votes, h.fit);
    }
    const Eigen::Matrix3d R = r.pose.linear();
    const Eigen::Vector3d t = r.pose.translation() * 1e3;
    std::printf("pose (model to camera, BOP convention):\nR = %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f\n"
                "t = %.3f %.3f %.3f (mm)\nscore %.4f, %.1f ms\n",
                R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2), t.x(), t.y(),
                t.z(), r.score, r.seconds * 1e3);
    if (!overlay.empty() || !each.empty()) {
      const auto silhouette = apps::rendererSilhouette(model->renderer(K)); // mesh or point cloud
      apps::Overlay o;
      o.box = box.clipped(depth.width, depth.height);
      const std::size_t n = r.iterations.size();
      for (std::size_t k = 0; k < n; ++k) {
        const bool last = k + 1 == n;
        o.poses.push_back({r.iterations[k].pose, "k" + std::to_string(k) + (last ? " (output)" : ""),
                           apps::overlayColour(k), last ? 2 : 1});
      }
      if (!overlay.empty()) {
        char title[128];
        std::snprintf(title, sizeof title, "hocp_register: %zu iterations, output score %.4f", n, r.score);
        o.title = title;
        apps::writeOverlayPng(overlay, depth, K, silhouette, o);
        std::printf("overlay: %s\n", overlay.c_str());
      }
      for (std::size_t k = 0; k < n && !each.empty(); ++k) {
        apps::Overlay one;
        one.box = o.box;
        one.poses = {o.poses[k]};
        one.poses[0].thickness = 2;
        char title[128];
        std::snprintf(title, sizeof title, "iteration k = %zu: score %.4f, %zu pixels kept", k,
                      r.iterations[k].score, r.iterations[k].pixels);
        one.title = title;
        apps::writeOverlayPng(eachPath(k), depth, K, silhouette, one);
        std::printf("overlay: %s\n", eachPath(k).c_str());
      }
    }
  }
  catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "hocp_register: %s\n%s", e.what(), kUsage);
    return 2;
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "hocp_register: %s\n", e.what());
    return 1;
  }
  return 0;
}
