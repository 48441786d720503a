// hocp_compare: every registration method that can run on one user's scene and model, side
// by side: pose, score, time and (with a ground truth) ADD, plus overlays. The methods are
// the benchmark's (eval/method.h, ihf_methods.h): nothing is re-implemented here.
#include "cli.h"
#include <hocp/eval/ihf_methods.h>
#include "inputs.h"
#include "overlay.h"
#include "scene_input.h"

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

void declareFlags(cli::CommandLine& cl)
{
  cl.section("the scene");
  apps::declareSceneFlags(cl);
  cl.numbers("box", "x,y,w,h", "coarse 2D box of the object in the image (pixels)")
      .number("box-margin", "M",
              "the box is the object's whole projection enlarged by M of its size on each side: the +refine "
              "methods' score then also weighs how a pose fills it (default -1: the box says nothing of the "
              "object's extent; hocp_bench's boxes are made with 0.1)")
      .section("the object")
      .text("model", "M", "mesh (PLY, OBJ, STL) or point cloud (PCD, or a PLY without faces)")
      .text("units", "mm|m|auto", "lengths in the model file (default auto: more than 10 across = mm)")
      .flag("symmetric", "score with ADI instead of ADD")
      .text("gt", "POSE", std::string("the ground truth, ") + apps::kPoseArgHelp)
      .text("gt-units", "m|mm|auto", apps::kPoseUnitsHelp)
      .renamed("gt-file", "--gt takes the file now: --gt FILE (12 numbers or a 4x4 matrix)")
      .section("the methods")
      .text("forest", "F.ihf", "a forest trained on the model: adds ihf-k0, ihf, ihf+icp")
      .text("ihf-options", "k=v,...", "inference options of the ihf methods (keys below)")
      .text("methods", "a,b,...",
            "default: icp,pcl-ppf,pcl-ppf+icp,cv-ppf,fpfh-sac+icp and, with --forest, "
            "ihf-k0,ihf,ihf+icp")
      .section("output")
      .text("out", "DIR", "overlays: DIR/<method>.png (ground truth white) and DIR/all.png")
      .flag("overwrite", "replace existing overlays")
      .epilogue("--ihf-options keys, with their defaults: " + ihfOptionsString(IhfOptions{}));
}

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

// ---------------------------------------------------------------------------------------------
// The scene: a depth image and K, plus the crop the methods share.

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
  apps::requireFile("model", path);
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

Pose parseGroundTruth(const cli::CommandLine& args)
{
  return apps::parsePoseArg("--gt", args.str("--gt"), args.str("--gt-units", "auto"));
}

// ---------------------------------------------------------------------------------------------

Box parseBox(const cli::CommandLine& args, const Intrinsics& K)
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
    throw Error("--box " + given + " lies outside the " + std::to_string(K.width) + "x" + std::to_string(K.height) +
                " image");
  if (c.x != box.x || c.y != box.y || c.width != box.width || c.height != box.height)
    std::printf("note: --box %s clipped to the image: %d,%d,%d,%d\n", given.c_str(), c.x, c.y, c.width, c.height);
  return c;
}

int run(const cli::CommandLine& args)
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
  std::vector<std::string> methods = cli::splitList(args.str("--methods"));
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

  const apps::SceneInput scene = apps::readSceneArgs(args);
  const Box box = parseBox(args, scene.K);
  const double box_margin = args.num("--box-margin", -1);
  if (const std::string problem = eval::boxMarginProblem(box_margin); !problem.empty())
    throw Error("--box-margin: " + problem);
  const std::optional<Pose> gt = args.has("--gt") ? std::optional<Pose>(parseGroundTruth(args)) : std::nullopt;
  const eval::ObjectModel model =
      loadModel(args.str("--model"), apps::parseUnitsArg(args.str("--units", "auto")), args.has("--symmetric"));

  // Methods: unknown names fail here, before any training.
  auto forests = std::make_shared<eval::ForestSource>();
  if (has_forest) {
    const std::string fp = args.str("--forest");
    apps::requireFile("forest", fp);
    auto forest = IhfModel::load(fp);
    const double ratio = forest->info.diameter / model.diameter;
    if (!(ratio > 0.8 && ratio < 1.25))
      std::printf("warning: the forest's object is %.0f mm across, the model %.0f mm: another object or other "
                  "units?\n",
                  forest->info.diameter * 1e3, model.diameter * 1e3);
    forests->add(model.obj_id, forest);
  }
  eval::registerIhfMethods(forests, args.str("--ihf-options"));
  std::vector<std::unique_ptr<eval::RegistrationMethod>> instances;
  for (const auto& m : methods)
    instances.push_back(eval::createMethod(m));

  // The crop every method shares: the scene's own points inside the box.
  pcl::PointCloud<pcl::PointXYZ>::Ptr crop;
  if (scene.fromCloud()) { // the sensor's own points, not back-projected depth
    crop = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    for (int y = box.y; y < box.y + box.height; ++y)
      for (int x = box.x; x < box.x + box.width; ++x)
        if (scene.depth(x, y) > 0) {
          const Eigen::Vector3f& p = scene.points[std::size_t(y) * std::size_t(scene.K.width) + std::size_t(x)];
          crop->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
        }
  }
  else
    crop = depthToCloud(scene.depth, scene.K, box);
  if (crop->size() < 30)
    throw Error("the box " + std::to_string(box.x) + "," + std::to_string(box.y) + "," + std::to_string(box.width) +
                "," + std::to_string(box.height) + " holds only " + std::to_string(crop->size()) +
                " depth points: not enough to register an object");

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
      in.box_margin = box_margin;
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
  std::printf("\n%-14s %-3s %8s %8s %8s %-24s %8s %-21s", "method", "ok", "score", "prep s", "time ms", "t [mm]",
              "rot deg", "axis");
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
      one.zoom = true;  // the box and as much around it
      one.shaded = {0}; // the method's pose, filled and shaded by its depth (when it found one)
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
  return cli::run("hocp_compare", [&] {
    cli::CommandLine args("hocp_compare",
                          "usage: hocp_compare (--scene S.pcd | --depth D.png --camera CAM) --model M --box x,y,w,h "
                          "[options]\n"
                          "Registers one object in one scene with every method that can run, side by side: pose, "
                          "error (with --gt) and time, and overlays.");
    declareFlags(args);
    return args.parse(argc, argv) ? run(args) : 0;
  });
}
