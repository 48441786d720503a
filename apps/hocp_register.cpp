// hocp_register: registers a trained object in one scene given a coarse 2D box; prints
// the pose (and each iteration's), and can write it as JSON, a pose file and overlays.
#include "cli.h"
#include "inputs.h"
#include "overlay.h"
#include "scene_input.h"

#include <hocp/eval/metrics.h>
#include <hocp/registration/ihf.h>
#include <hocp/core/atomic_file.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace {

using namespace hocp;
using nlohmann::json;

void declareFlags(cli::CommandLine& cl)
{
  cl.section("the scene");
  apps::declareSceneFlags(cl);
  cl.numbers("box", "x,y,w,h", "coarse 2D box of the object (pixels; w, h >= 1, at least partly in the image)")
      .section("the forest")
      .text("forest", "F.ihf", "the object's forest (hocp_train)")
      .integer("iterations", "K", "refinement iterations (default 5)")
      .text("ihf-options", "k=v,...", "other inference options, e.g. stride=6,silhouette_mask=1 (keys below)")
      .section("the ground truth (optional)")
      .text("gt", "POSE", std::string("the true pose, to print the error as hocp_compare does: ") + apps::kPoseArgHelp)
      .text("gt-units", "m|mm|auto", apps::kPoseUnitsHelp)
      .flag("symmetric", "the error is ADI instead of ADD (a symmetric object)")
      .section("output")
      .text("json", "FILE.json",
            "the pose, score, every iteration and hypothesis, the timing and (with --gt) the errors, machine-readable")
      .text("pose", "FILE.txt", "the pose as a 4x4 matrix (metres), the form --gt reads")
      .text("overlay", "OUT.png",
            "depth image with the pose outline of every iteration (legend k0, k1, ...; the returned pose is drawn "
            "thickest, last, filled and shaded by its depth, and marked \"(output)\"; the pixels clutter removal "
            "dropped tinted magenta)")
      .text("overlay-each", "PREFIX",
            "one overlay per iteration: PREFIX_k0.png, PREFIX_k1.png, ... (the pixels removed before that iteration "
            "tinted)")
      .flag("overlay-full", "overlays of the whole image (default: zoomed to the box and as much around it)")
      .flag("overwrite", "replace existing output files")
      .flag("allow-unusual-scale",
            "register a crop whose depth or size is off by a factor of ten or more from what the forest was "
            "trained for (refused otherwise: depth in another unit, or a box for another object)")
      .epilogue("--ihf-options keys, with their defaults: " + ihfOptionsString(IhfOptions{}));
}

std::string poseText(const Pose& p)
{
  char buf[512];
  std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g %.17g\n%.17g %.17g %.17g %.17g\n%.17g %.17g %.17g %.17g\n0 0 0 1\n",
                p(0, 0), p(0, 1), p(0, 2), p(0, 3), p(1, 0), p(1, 1), p(1, 2), p(1, 3), p(2, 0), p(2, 1), p(2, 2),
                p(2, 3));
  return buf;
}

Box parseBox(const cli::CommandLine& args)
{
  const auto b = args.list("--box", {});
  if (b.size() != 4)
    throw std::invalid_argument("--box takes x,y,w,h");
  for (double v : b)
    if (v != std::floor(v) || std::abs(v) > 1e6)
      throw std::invalid_argument("--box takes whole pixels x,y,w,h");
  const Box box{int(b[0]), int(b[1]), int(b[2]), int(b[3])};
  if (box.empty())
    throw std::invalid_argument("--box " + args.str("--box") + " is empty: w and h must be >= 1");
  return box;
}

int registerObject(const cli::CommandLine& args)
{
  IhfOptions io;
  setIhfOptions(io, args.str("--ihf-options"));
  refuseHeldBackIterations(io, "hocp_register");
  io.iterations = int(args.integer("--iterations", io.iterations));
  if (io.iterations < 0)
    throw std::invalid_argument("--iterations must be >= 0");
  // Every file this run would write, checked before any work.
  const std::string overlay = args.str("--overlay"), each = args.str("--overlay-each");
  const std::string json_path = args.str("--json"), pose_path = args.str("--pose");
  std::vector<std::string> outputs;
  for (const std::string& o : {overlay, json_path, pose_path})
    if (!o.empty())
      outputs.push_back(o);
  auto eachPath = [&](std::size_t k) { return each + "_k" + std::to_string(k) + ".png"; };
  if (!each.empty())
    for (int k = 0; k <= io.iterations; ++k)
      outputs.push_back(eachPath(std::size_t(k)));
  apps::checkOutputFiles(outputs, args.has("--overwrite"));
  // The cheap checks first: the box and the ground truth, then the scene, then the forest.
  const Box box = parseBox(args);
  std::optional<Pose> gt;
  if (args.has("--gt"))
    gt = apps::parsePoseArg("--gt", args.str("--gt"), args.str("--gt-units", "auto"));
  else if (args.has("--symmetric") || args.has("--gt-units"))
    throw std::invalid_argument("--symmetric and --gt-units go with --gt");
  const apps::SceneInput scene = apps::readSceneArgs(args);
  const Intrinsics& K = scene.K;
  if (box.clipped(K.width, K.height).empty())
    throw Error("--box " + args.str("--box") + " lies outside the " + std::to_string(K.width) + "x" +
                std::to_string(K.height) +
                (scene.fromCloud() ? " scene '" + args.str("--scene") : " depth image '" + args.str("--depth")) + "'");
  const auto model = IhfModel::load(args.required("--forest"));
  const IhfEstimator estimator(model, io);
  const IhfResult r = scene.fromCloud() ? estimator.estimate(PointsView::of(scene.points, K.width, K.height), K, box)
                                        : estimator.estimate(scene.depth, K, box);
  if (!r.warning.empty()) {
    if (!args.has("--allow-unusual-scale"))
      throw Error(r.warning + " (--allow-unusual-scale registers it anyway)");
    std::fprintf(stderr, "hocp_register: warning: %s\n", r.warning.c_str());
  }
  if (!r.ok) {
    std::fprintf(stderr, "hocp_register: no pose: %s\n", r.error.c_str());
    return 1;
  }
  // The error of a pose against --gt, as hocp_compare and hocp_bench give it.
  const bool symmetric = args.has("--symmetric");
  const char* error_name = symmetric ? "ADI" : "ADD";
  const eval::ModelPoints error_points(gt ? model->points() : std::vector<Eigen::Vector3f>{}); // one k-d tree
  auto error = [&](const Pose& p) { return error_points.error(*gt, p, symmetric); };
  const double diameter = model->info.diameter;
  auto errorText = [&](const Pose& p) {
    if (!gt)
      return std::string();
    const double e = error(p);
    char buf[96];
    std::snprintf(buf, sizeof buf, ", %s %.1f mm (%.3f diameters%s)", error_name, e * 1e3, e / diameter,
                  eval::isCorrect(e, diameter, 0.10) ? ", correct" : "");
    return std::string(buf);
  };

  json out = {{"forest", args.str("--forest")},
              {"box", {box.x, box.y, box.width, box.height}},
              {"ihf_options", ihfOptionsString(io)},
              {"stop", ihfStopName(r.stop)},
              {"warning", r.warning},
              {"output_iteration", r.output_iteration},
              {"pose", apps::poseRows(r.pose)},
              {"score", r.score},
              {"seconds", r.seconds}};
  json iterations = json::array(), hypotheses = json::array();
  for (std::size_t k = 0; k < r.iterations.size(); ++k) {
    const auto& it = r.iterations[k];
    const Eigen::Vector3d t = it.pose.translation() * 1e3;
    std::printf("iteration %zu: t = [%.1f %.1f %.1f] mm, score %.4f, %zu pixels, %zu patches, %.1f ms"
                " (features %.1f, forest %.1f, modes %.1f)%s\n",
                k, t.x(), t.y(), t.z(), it.score, it.pixels, it.patches, it.seconds * 1e3, it.seconds_features * 1e3,
                it.seconds_forest * 1e3, it.seconds_modes * 1e3, errorText(it.pose).c_str());
    json j = {{"pose", apps::poseRows(it.pose)},
              {"score", it.score},
              {"pixels", it.pixels},
              {"patches", it.patches},
              {"seconds", it.seconds},
              {"seconds_features", it.seconds_features},
              {"seconds_forest", it.seconds_forest},
              {"seconds_modes", it.seconds_modes},
              {"seconds_verify", it.seconds_verify},
              {"seconds_removal", it.seconds_removal}};
    if (gt)
      j["error"] = error(it.pose);
    iterations.push_back(j);
  }
  for (std::size_t i = 0; i < r.top.size(); ++i) {
    const auto& h = r.top[i];
    const Eigen::Vector3d t = h.pose.translation() * 1e3;
    const double angle = Eigen::AngleAxisd(h.pose.linear().transpose() * r.pose.linear()).angle();
    std::printf("hypothesis %zu: t = [%.1f %.1f %.1f] mm, %.1f deg from the output, votes %.4f, fit %.3f%s\n", i, t.x(),
                t.y(), t.z(), angle * 180 / M_PI, h.votes, h.fit, errorText(h.pose).c_str());
  }
  for (const auto& h : r.pool) {
    json j = {{"pose", apps::poseRows(h.pose)}, {"score", h.score}, {"votes", h.votes}, {"fit", h.fit}};
    if (gt)
      j["error"] = error(h.pose);
    hypotheses.push_back(j);
  }
  out["iterations"] = iterations;
  out["hypotheses"] = hypotheses; // the output iteration's top first, then the others' (IhfResult::pool)
  if (gt) {
    out["ground_truth"] = apps::poseRows(*gt);
    out["error_metric"] = error_name;
    const double e = error(r.pose);
    out["error"] = e;
    out["diameter"] = diameter;
    out["correct"] = eval::isCorrect(e, diameter, 0.10);
  }
  const Eigen::Matrix3d R = r.pose.linear();
  const Eigen::Vector3d t = r.pose.translation() * 1e3;
  std::printf("output: iteration %zu (%s)\n", r.output_iteration,
              io.output_best ? "the best-scoring iteration" : "the last iteration");
  std::printf("pose (model to camera, BOP convention):\nR = %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f\n"
              "t = %.3f %.3f %.3f (mm)\nscore %.4f, %.1f ms%s\n",
              R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2), t.x(), t.y(), t.z(),
              r.score, r.seconds * 1e3, errorText(r.pose).c_str());
  if (!json_path.empty()) {
    writeStringAtomically(json_path, out.dump(2) + "\n");
    std::printf("json: %s\n", json_path.c_str());
  }
  if (!pose_path.empty()) {
    writeStringAtomically(pose_path, poseText(r.pose));
    std::printf("pose: %s\n", pose_path.c_str());
  }
  if (!overlay.empty() || !each.empty()) {
    const auto silhouette = apps::rendererSilhouette(model->renderer(K)); // mesh or point cloud
    apps::Overlay o;
    o.box = box.clipped(K.width, K.height);
    o.ground_truth = gt;
    o.zoom = !args.has("--overlay-full");
    o.kept = r.kept; // what clutter removal left at the end
    const std::size_t n = r.iterations.size();
    for (std::size_t k = 0; k < n; ++k) {
      const bool output = k == r.output_iteration; // the pose printed above
      o.poses.push_back({r.iterations[k].pose, "k" + std::to_string(k) + (output ? " (output)" : ""),
                         apps::overlayColour(k), output ? 3 : 1});
    }
    // The output drawn last, so that no other outline hides it.
    std::rotate(o.poses.begin() + long(r.output_iteration), o.poses.begin() + long(r.output_iteration) + 1,
                o.poses.end());
    o.shaded = {o.poses.size() - 1}; // the output, filled and shaded by its depth
    if (!overlay.empty()) {
      char title[128];
      std::snprintf(title, sizeof title, "hocp_register: %zu iterations, output k%zu, score %.4f", n,
                    r.output_iteration, r.score);
      o.title = title;
      apps::writeOverlayPng(overlay, scene.depth, K, silhouette, o);
      std::printf("overlay: %s\n", overlay.c_str());
    }
    for (std::size_t k = 0; k < n && !each.empty(); ++k) {
      apps::Overlay one;
      one.box = o.box;
      one.ground_truth = gt;
      one.poses = {{r.iterations[k].pose, "k" + std::to_string(k), apps::overlayColour(k), 2}};
      one.shaded = {0};
      one.zoom = o.zoom;
      one.kept = r.iterations[k].seen; // what this iteration saw: the clutter removed before it tinted
      char title[128];
      std::snprintf(title, sizeof title, "iteration k = %zu%s: score %.4f, %zu pixels kept", k,
                    k == r.output_iteration ? " (output)" : "", r.iterations[k].score, r.iterations[k].pixels);
      one.title = title;
      apps::writeOverlayPng(eachPath(k), scene.depth, K, silhouette, one);
      std::printf("overlay: %s\n", eachPath(k).c_str());
    }
  }
  return 0;
}

} // namespace

int main(int argc, char** argv)
{
  return cli::run("hocp_register", [&] {
    cli::CommandLine args("hocp_register",
                          "usage: hocp_register --forest F.ihf (--depth D.png --camera CAM | --scene S.pcd) "
                          "--box x,y,w,h [options]\n"
                          "Registers a trained object in one scene given a coarse 2D box: prints the pose, each "
                          "iteration's and the hypotheses (with --gt, their errors), and can write them as JSON and "
                          "draw overlays.");
    declareFlags(args);
    return args.parse(argc, argv) ? registerObject(args) : 0;
  });
}
