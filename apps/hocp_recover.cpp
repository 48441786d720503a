// hocp_recover: how well ICP, PPF and the iterative Hough forest recover a known pose of an
// object in one scene from perturbed starting poses (doc/cloud_models.md). Each trial
// perturbs the known pose by a rotation about a random axis through the object's centre
// and a translation in a random direction; ICP starts from the perturbed pose, PPF and the
// forest only see the coarse box the perturbed pose projects to. Prints a markdown table
// (method x perturbation level: success rate, median ADD, median time).
#include "cli.h"
#include <hocp/eval/ihf_methods.h>
#include "inputs.h"
#include "scene_input.h"

#include <hocp/eval/bop.h>
#include <hocp/core/stopwatch.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/refine.h>
#include <hocp/registration/ihf.h>
#include <hocp/core/atomic_file.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/pcl_conversions.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>
#include <sstream>

namespace {

void declareFlags(hocp::cli::CommandLine& cl)
{
  cl.section("the scene");
  hocp::apps::declareSceneFlags(cl);
  cl.section("the object and the trials")
      .text("cloud-model", "FILE", "the object as a point cloud (e.g. a scan), model frame")
      .text("model", "MESH", "the object as a mesh")
      .text("units", "mm|m|auto", "lengths in the model file (default auto)")
      .text("gt", "POSE", std::string("the known pose, ") + hocp::apps::kPoseArgHelp)
      .text("gt-units", "m|mm|auto", hocp::apps::kPoseUnitsHelp)
      .text("forest", "F.ihf", "a forest of this object: adds ihf and ihf+icp")
      .text("methods", "A,B,...", "default icp,pcl-ppf,pcl-ppf+icp,ihf,ihf+icp (ihf* need --forest)")
      .numbers("rotations", "A,...", "rotation perturbations, degrees (default 5,10,20,30,45)")
      .numbers("translations", "T,...", "translation perturbations, mm (default 10,20,40)")
      .integer("trials", "T", "trials per (rotation, translation) level (default 10)")
      .integer("seed", "S", "seed of the perturbations (default 1)")
      .number("threshold", "Z", "correct = ADD below Z * diameter (default 0.10)")
      .numbers("viewpoint", "X,Y,Z",
               "a cloud model's normals point towards this model-frame point (default: the camera at --gt, the side a "
               "scan was taken from)")
      .text("ihf-options", "k=v,...", "inference options of ihf and ihf+icp (keys below)")
      .text("out", "FILE.md", "also write the report (atomically)")
      .flag("overwrite", "replace an existing --out file")
      .epilogue("--ihf-options keys, with their defaults: " + hocp::ihfOptionsString(hocp::IhfOptions{}));
}

using hocp::Error;

// The object for the methods: ADD points, diameter, and eval's ObjectModel (surface
// points with normals; for a cloud, its mesh holds the points as vertices so that the
// baselines find its bounding box).
struct Object {
  std::string name;
  std::vector<Eigen::Vector3f> points; ///< for ADD and the box
  double diameter = 0;
  hocp::eval::ObjectModel model;
};

Object loadObject(const hocp::cli::CommandLine& args, const hocp::Pose& gt)
{
  if (args.has("--cloud-model") == args.has("--model"))
    throw std::invalid_argument("give exactly one of --cloud-model CLOUD and --model MESH");
  const hocp::LengthUnit unit = hocp::apps::parseUnitsArg(args.str("--units", "auto"));
  Object o;
  if (args.has("--model")) {
    hocp::Mesh mesh = hocp::loadMesh(args.required("--model"), unit);
    o.name = args.required("--model");
    o.points = mesh.vertices;
    o.diameter = mesh.diameter();
    o.model = hocp::eval::makeObjectModel(0, std::move(mesh), o.diameter);
  }
  else {
    const hocp::PointCloudModel cloud = hocp::loadPointCloudModel(args.required("--cloud-model"), unit);
    o.name = args.required("--cloud-model");
    o.points = cloud.points;
    o.diameter = cloud.diameter();
    // The normals point to the side the scan was taken from: a partial scan's outward side.
    Eigen::Vector3f vp = gt.inverse().translation().cast<float>();
    if (args.has("--viewpoint")) {
      const auto v = args.list("--viewpoint", {});
      if (v.size() != 3)
        throw std::invalid_argument("--viewpoint takes X,Y,Z");
      vp = Eigen::Vector3f(float(v[0]), float(v[1]), float(v[2]));
    }
    o.model = hocp::eval::makeObjectModel(0, cloud, false, &vp);
  }
  hocp::apps::checkModelUnitsArg(o.diameter, "model '" + o.name + "'");
  return o;
}

Eigen::Vector3d randomDirection(std::mt19937_64& rng)
{
  std::normal_distribution<double> n(0, 1);
  for (;;) {
    const Eigen::Vector3d v(n(rng), n(rng), n(rng));
    if (v.norm() > 1e-6)
      return v.normalized();
  }
}

struct Level {
  double rotation_deg = 0, translation_mm = 0;
};

struct Cell {
  std::vector<double> add;     ///< metres, +inf = no pose
  std::vector<double> seconds; ///< of estimate()
  int correct = 0;
};

double boxIoU(const hocp::Box& a, const hocp::Box& b)
{
  const int x0 = std::max(a.x, b.x), y0 = std::max(a.y, b.y);
  const int x1 = std::min(a.x + a.width, b.x + b.width), y1 = std::min(a.y + a.height, b.y + b.height);
  const double inter = double(std::max(0, x1 - x0)) * std::max(0, y1 - y0);
  const double uni = double(a.width) * a.height + double(b.width) * b.height - inter;
  return uni > 0 ? inter / uni : 0.0;
}

std::string fmt(const char* f, double v)
{
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string cellText(const Cell& c)
{
  const double add = hocp::eval::median(c.add);
  const double ms = hocp::eval::median(c.seconds) * 1e3;
  return std::to_string(c.correct) + "/" + std::to_string(c.add.size()) + ", " +
         (std::isfinite(add) ? fmt("%.1f", add * 1e3) : std::string("-")) + " mm, " + fmt("%.0f", ms) + " ms";
}

} // namespace

int main(int argc, char** argv)
{
  using namespace hocp;
  return cli::run("hocp_recover", [&] {
    cli::CommandLine args(
        "hocp_recover",
        "usage: hocp_recover (--scene SCENE.pcd | --depth D.png --camera CAM)\n                    (--cloud-model "
        "M.pcd|ply | --model MESH) --gt POSE [options]\nRecovers a known pose from perturbed starts with ICP, PPF and "
        "the forest (e.g. on a real scan): how often each method gets back, and how fast.");
    declareFlags(args);
    if (!args.parse(argc, argv))
      return 0;
    // The report's file, checked before the trials (minutes to hours).
    const std::string out = args.str("--out");
    if (!out.empty()) {
      const std::filesystem::path dir = std::filesystem::path(out).parent_path();
      if (std::filesystem::is_directory(out))
        throw std::invalid_argument("--out '" + out + "' is a folder; give a file name (e.g. report.md)");
      if (std::filesystem::exists(out) && !args.has("--overwrite"))
        throw std::invalid_argument("'" + out + "' exists (use --overwrite to replace it)");
      if (!dir.empty() && !std::filesystem::is_directory(dir))
        throw std::invalid_argument("--out '" + out + "': no folder '" + dir.string() + "'");
    }
    const long long trials = args.integer("--trials", 10);
    if (trials < 1 || trials > 100000)
      throw std::invalid_argument("--trials must be 1..100000");
    const long long seed = args.integer("--seed", 1);
    if (seed < 0)
      throw std::invalid_argument("--seed must be a non-negative integer");
    const double z = args.num("--threshold", 0.10);
    if (!(z > 0 && z < 10))
      throw std::invalid_argument("--threshold must be a positive fraction of the diameter");
    const auto rotations = args.list("--rotations", {5, 10, 20, 30, 45});
    const auto translations = args.list("--translations", {10, 20, 40});
    for (double r : rotations)
      if (!(r >= 0 && r <= 180))
        throw std::invalid_argument("--rotations are degrees in 0..180");
    for (double t : translations)
      if (!(t >= 0 && t <= 10000))
        throw std::invalid_argument("--translations are millimetres in 0..10000");

    const Pose gt = hocp::apps::parsePoseArg("--gt", args.required("--gt"), args.str("--gt-units", "auto"));
    const hocp::apps::SceneInput scene = hocp::apps::readSceneArgs(args);
    const Object obj = loadObject(args, gt);
    const Box gt_box = hocp::projectedBox(obj.points, gt, scene.K, 0.0).clipped(scene.K.width, scene.K.height);
    if (gt_box.empty())
      throw Error("the model at --gt does not project into the scene's image: wrong pose or units?");

    // Methods.
    std::vector<std::string> methods;
    {
      std::stringstream ss(args.str("--methods", "icp,pcl-ppf,pcl-ppf+icp,ihf,ihf+icp"));
      for (std::string m; std::getline(ss, m, ',');)
        if (!m.empty())
          methods.push_back(m);
    }
    if (methods.empty())
      throw std::invalid_argument("--methods is empty");
    std::shared_ptr<const IhfModel> forest;
    if (args.has("--forest")) {
      forest = IhfModel::load(args.required("--forest"));
      if (std::abs(forest->info.diameter - obj.diameter) > 0.05 * obj.diameter)
        std::fprintf(stderr,
                     "hocp_recover: warning: the forest's object is %.1f mm across, the model %.1f mm: "
                     "is it the forest of this model?\n",
                     forest->info.diameter * 1e3, obj.diameter * 1e3);
      auto source = std::make_shared<eval::ForestSource>();
      source->add(0, forest);
      eval::registerIhfMethods(source, args.str("--ihf-options"));
    }
    // With pcl-ppf also run, pcl-ppf+icp is its pose refined by the ICP that method uses
    // (eval::refineWithIcp): PPF is deterministic, so this is what pcl-ppf+icp computes,
    // without a second PPF search (seconds each on this scene).
    const bool ppf_derived = std::count(methods.begin(), methods.end(), "pcl-ppf") &&
                             std::count(methods.begin(), methods.end(), "pcl-ppf+icp");
    std::vector<std::unique_ptr<eval::RegistrationMethod>> impl; // null: derived
    std::vector<std::string> skipped;
    std::vector<double> train_seconds;
    for (auto it = methods.begin(); it != methods.end();) {
      if (it->rfind("ihf", 0) == 0 && !forest) {
        skipped.push_back(*it);
        it = methods.erase(it);
        continue;
      }
      impl.push_back(ppf_derived && *it == "pcl-ppf+icp" ? nullptr : eval::createMethod(*it));
      ++it;
    }
    const std::size_t ppf_index = std::size_t(std::find(methods.begin(), methods.end(), "pcl-ppf") - methods.begin());
    if (!skipped.empty())
      std::fprintf(stderr, "hocp_recover: no --forest: leaving out the forest methods\n");
    if (methods.empty())
      throw std::invalid_argument("no method left to run (the forest methods need --forest)");
    for (std::size_t m = 0; m < impl.size(); ++m) {
      std::fprintf(stderr, "hocp_recover: preparing %s\n", methods[m].c_str());
      train_seconds.push_back(impl[m] ? impl[m]->prepare(obj.model) : 0.0);
    }
    if (ppf_derived)
      train_seconds[std::size_t(std::find(methods.begin(), methods.end(), "pcl-ppf+icp") - methods.begin())] =
          train_seconds[ppf_index];

    // Trials.
    std::vector<Level> levels;
    for (double r : rotations)
      for (double t : translations)
        levels.push_back({r, t});
    const eval::ModelPoints add_points(obj.points);
    const Eigen::Vector3d centre = obj.model.mesh.bounds().center().cast<double>();
    std::mt19937_64 rng{std::uint64_t(seed)};
    std::vector<std::vector<Cell>> cells(levels.size(), std::vector<Cell>(methods.size()));
    std::vector<Cell> start(levels.size()), totals(methods.size());
    std::vector<std::vector<double>> box_iou(levels.size()); // perturbed box vs the true one
    const Box true_box = hocp::projectedBox(obj.points, gt, scene.K, 0.10).clipped(scene.K.width, scene.K.height);
    const double threshold = z * obj.diameter;
    for (std::size_t l = 0; l < levels.size(); ++l) {
      for (int k = 0; k < trials; ++k) {
        // Rotation about a random axis through the object's centre, then a translation in
        // a random direction (camera frame).
        const Eigen::Vector3d axis = randomDirection(rng), dir = randomDirection(rng);
        const Eigen::Matrix3d dR = Eigen::AngleAxisd(levels[l].rotation_deg * M_PI / 180, axis).toRotationMatrix();
        const Eigen::Vector3d c_cam = gt * centre;
        Pose P = Pose::Identity();
        P.linear() = dR * gt.linear();
        P.translation() = dR * (gt.translation() - c_cam) + c_cam + dir * levels[l].translation_mm * 1e-3;
        const double start_add = add_points.add(gt, P);
        start[l].add.push_back(start_add);
        start[l].seconds.push_back(0);
        start[l].correct += start_add < threshold;

        const Box box = hocp::projectedBox(obj.points, P, scene.K, 0.10).clipped(scene.K.width, scene.K.height);
        box_iou[l].push_back(boxIoU(box, true_box));
        const auto crop = depthToCloud(scene.depth, scene.K, box);
        std::vector<eval::MethodResult> results(impl.size());
        // Derived methods after the ones they refine.
        std::vector<std::size_t> order;
        for (std::size_t m = 0; m < impl.size(); ++m)
          if (impl[m])
            order.push_back(m);
        for (std::size_t m = 0; m < impl.size(); ++m)
          if (!impl[m])
            order.push_back(m);
        for (const std::size_t m : order) {
          eval::MethodInput in;
          in.depth = &scene.depth;
          in.K = scene.K;
          in.box = box;
          in.crop = crop;
          in.model = &obj.model;
          in.initial_guess = methods[m] == "icp" ? &P : nullptr; // the others ignore a start
          eval::MethodResult& r = results[m];
          if (box.empty())
            r.error = "the perturbed pose projects outside the image";
          else if (impl[m])
            r = impl[m]->estimate(in);
          else {
            r = results[ppf_index];
            if (r.ok) {
              const auto t0 = StageClock::now();
              r.pose = eval::refineWithIcp(obj.model, *crop, r.pose).pose;
              r.seconds += secondsSince(t0);
            }
          }
          const double add = r.ok ? add_points.add(gt, r.pose) : std::numeric_limits<double>::infinity();
          for (Cell* c : {&cells[l][m], &totals[m]}) {
            c->add.push_back(add);
            c->seconds.push_back(r.seconds);
            c->correct += add < threshold;
          }
        }
      }
      std::fprintf(stderr, "hocp_recover: level %zu/%zu (%.0f deg, %.0f mm) done\n", l + 1, levels.size(),
                   levels[l].rotation_deg, levels[l].translation_mm);
    }

    // Report.
    std::ostringstream md;
    md << "Scene: `" << (args.has("--scene") ? args.str("--scene") : args.str("--depth")) << "` (" << scene.K.width
       << "x" << scene.K.height << ", fx " << fmt("%.1f", scene.K.fx) << ", fy " << fmt("%.1f", scene.K.fy) << ", cx "
       << fmt("%.1f", scene.K.cx) << ", cy " << fmt("%.1f", scene.K.cy) << ")  \n"
       << "Model: `" << obj.name << "` (" << obj.points.size() << " points, diameter "
       << fmt("%.1f", obj.diameter * 1e3) << " mm); correct = ADD below " << fmt("%.2f", z) << " diameter ("
       << fmt("%.1f", threshold * 1e3) << " mm) over the model's points  \n";
    if (forest)
      md << "Forest: `" << args.str("--forest") << "` (" << (forest->fromCloud() ? "point-cloud" : "mesh")
         << " model)  \n";
    md << "Trials: " << trials << " per level, seed " << std::uint64_t(seed)
       << "; perturbation = rotation by the level's angle about a random axis through the object's centre, "
          "then translation by the level's distance in a random direction. icp starts from the perturbed pose; "
          "the other methods ignore it and see the box the model projects to at the perturbed pose, +10% "
          "per side. Cells: correct/trials, median ADD (- when most trials fail), median time; the start column "
          "also has the median IoU of that box with the box of the known pose.";
    if (ppf_derived)
      md << " pcl-ppf+icp is pcl-ppf's pose refined by the ICP of that method (its time includes the PPF run).";
    md << "\n\n";
    md << "| rotation | translation | start |";
    for (const auto& m : methods)
      md << " " << m << " |";
    md << "\n|---|---|---|";
    for (std::size_t m = 0; m < methods.size(); ++m)
      md << "---|";
    md << "\n";
    for (std::size_t l = 0; l < levels.size(); ++l) {
      md << "| " << fmt("%g", levels[l].rotation_deg) << " deg | " << fmt("%g", levels[l].translation_mm) << " mm | "
         << start[l].correct << "/" << trials << ", " << fmt("%.1f", eval::median(start[l].add) * 1e3)
         << " mm, box IoU " << fmt("%.2f", eval::median(box_iou[l])) << " |";
      for (std::size_t m = 0; m < methods.size(); ++m)
        md << " " << cellText(cells[l][m]) << " |";
      md << "\n";
    }
    md << "| all | | |";
    for (std::size_t m = 0; m < methods.size(); ++m)
      md << " **" << cellText(totals[m]) << "** |";
    md << "\n\nPreparation (training) per method:";
    for (std::size_t m = 0; m < methods.size(); ++m)
      md << " " << methods[m] << " " << fmt("%.1f", train_seconds[m]) << " s" << (m + 1 < methods.size() ? "," : ".");
    md << "\n";
    const std::string text = md.str();
    std::printf("%s", text.c_str());
    if (!out.empty()) {
      writeStringAtomically(out, text);
      std::fprintf(stderr, "hocp_recover: wrote '%s'\n", out.c_str());
    }
    return 0;
  });
}
