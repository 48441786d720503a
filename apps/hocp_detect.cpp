// hocp_detect: every instance of every known object in one depth image, without a box
// (issue 19): prints each instance (object, confidence, pose) and can write them as JSON,
// as a BOP results CSV and as an overlay with each instance in its colour.
#include "cli.h"
#include "overlay.h"
#include "scene_input.h"

#include <hocp/detection/detector.h>
#include <hocp/eval/bop.h>
#include <hocp/render/atomic_file.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

namespace {

using namespace hocp;
using nlohmann::json;

void declareFlags(cli::CommandLine& cl)
{
  cl.section("the scene");
  apps::declareSceneFlags(cl);
  cl.section("the objects")
      .text("forests", "DIR",
            "every forest in DIR: obj_XXXXXX.ihf (object id XXXXXX, as hocp_bench reads them) or *.ihf")
      .text("forest", "F.ihf,...", "the forests, comma-separated (object ids 1, 2, ... in that order)")
      .text("calibration", "FILE.json",
            "the score calibration of every object (hocp::ScoreCalibration::save() writes one); without it the "
            "confidence is the score")
      .section("detection")
      .number("min-confidence", "P", "instances below this confidence are not returned (default 0.65)")
      .text("ihf-options", "k=v,...", "the forest's inference options per proposal (default iterations=2)")
      .section("output")
      .text("json", "FILE.json", "every instance (object, confidence, score, pose, explained pixels) and the timing")
      .text("bop-csv", "FILE.csv", "the instances as a BOP results file (scene_id,im_id,obj_id,score,R,t,time)")
      .integer("scene-id", "N", "the scene id the BOP CSV gives (default 0)")
      .integer("im-id", "N", "the image id the BOP CSV gives (default 0)")
      .text("overlay", "OUT.png",
            "the depth image with each instance filled in its colour and outlined, the legend giving its object and "
            "confidence")
      .flag("overwrite", "replace existing output files")
      .epilogue("--ihf-options keys, with their defaults: " + ihfOptionsString(DetectorOptions::defaultInference()));
}

/** An object forest and the id it is detected as. */
struct ForestFile {
  int obj_id = 0;
  std::string path;
};

/** The forests of --forests DIR or --forest F,...: ids from obj_XXXXXX names, else their order. */
std::vector<ForestFile> forestFiles(const cli::CommandLine& args)
{
  if (args.has("--forests") == args.has("--forest"))
    throw std::invalid_argument("give the objects with --forests DIR or with --forest F.ihf,... (one of the two)");
  std::vector<std::string> paths;
  if (args.has("--forest")) {
    paths = cli::splitList(args.str("--forest"));
    for (const auto& p : paths)
      apps::requireFile("forest", p);
  }
  else {
    const std::string dir = args.str("--forests");
    if (!std::filesystem::is_directory(dir))
      throw Error("--forests '" + dir + "' is not a folder");
    for (const auto& e : std::filesystem::directory_iterator(dir))
      if (e.is_regular_file() && e.path().extension() == ".ihf")
        paths.push_back(e.path().string());
    std::sort(paths.begin(), paths.end());
    if (paths.empty())
      throw Error("--forests '" + dir + "' holds no .ihf file (hocp_train writes them)");
  }
  std::vector<ForestFile> out;
  const std::regex bop_name("obj_0*([0-9]+)\\.ihf");
  bool all_bop = true;
  for (const auto& p : paths) {
    std::smatch m;
    const std::string name = std::filesystem::path(p).filename().string();
    if (std::regex_match(name, m, bop_name))
      out.push_back({std::stoi(m[1].str()), p});
    else
      all_bop = false;
  }
  if (!all_bop) { // not all BOP names: ids in the order given
    out.clear();
    for (std::size_t i = 0; i < paths.size(); ++i)
      out.push_back({int(i) + 1, paths[i]});
  }
  return out;
}

json poseJson(const Pose& p)
{
  json rows = json::array();
  for (int r = 0; r < 4; ++r)
    rows.push_back({p(r, 0), p(r, 1), p(r, 2), p(r, 3)});
  return rows;
}

int detectInstances(const cli::CommandLine& args)
{
  // Every file this run would write, checked before any work.
  const std::string json_path = args.str("--json"), csv_path = args.str("--bop-csv"), overlay = args.str("--overlay");
  for (const std::string& o : {json_path, csv_path, overlay}) {
    if (o.empty())
      continue;
    if (std::filesystem::exists(o) && !args.has("--overwrite"))
      throw std::invalid_argument("'" + o + "' exists (use --overwrite to replace it)");
    const auto dir = std::filesystem::path(o).parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir))
      throw std::invalid_argument("'" + o + "': no folder '" + dir.string() + "'");
  }
  if ((args.has("--scene-id") || args.has("--im-id")) && csv_path.empty())
    throw std::invalid_argument("--scene-id and --im-id go with --bop-csv");
  DetectorOptions options;
  setIhfOptions(options.ihf, args.str("--ihf-options"));
  options.min_confidence = args.num("--min-confidence", options.min_confidence);
  const std::vector<ForestFile> files = forestFiles(args);
  ScoreCalibration calibration;
  if (args.has("--calibration"))
    calibration = ScoreCalibration::load(args.str("--calibration"));
  const apps::SceneInput scene = apps::readSceneArgs(args);
  const Intrinsics& K = scene.K;

  Detector detector(options);
  std::vector<std::shared_ptr<const IhfModel>> forests;
  for (const auto& f : files) {
    forests.push_back(IhfModel::load(f.path));
    detector.addObject(f.obj_id, forests.back(), calibration);
  }
  const DetectionResult r = detector.detect(scene.depth, K);

  std::printf("%zu instance(s) of %zu object(s) in %.3f s (%zu proposals from %zu regions, %d registrations; "
              "proposals %.3f s, registration %.3f s, suppression %.3f s)%s\n",
              r.instances.size(), files.size(), r.seconds, r.proposals.size(), r.regions.boxes.size(), r.registrations,
              r.seconds_proposals, r.seconds_registration, r.seconds_suppression,
              calibration.fitted ? "" : "; uncalibrated: the confidence is the score");
  json instances = json::array();
  std::vector<bop::Estimate> estimates;
  for (const auto& d : r.instances) {
    const Eigen::Vector3d t = d.pose.translation();
    std::printf("  obj %d (%s): confidence %.3f, score %.3f, t = (%.4f, %.4f, %.4f) m, %d pixels explained\n", d.obj_id,
                d.name.c_str(), d.confidence, d.score, t.x(), t.y(), t.z(), d.explained_pixels);
    const Box& b = d.explained_box;
    instances.push_back({{"obj_id", d.obj_id},
                         {"name", d.name},
                         {"confidence", d.confidence},
                         {"calibrated", d.calibrated},
                         {"score", d.score},
                         {"pose", poseJson(d.pose)},
                         {"explained_pixels", d.explained_pixels},
                         {"explained_box", {b.x, b.y, b.width, b.height}},
                         {"round", d.round}});
    estimates.push_back({int(args.integer("--scene-id", 0)), int(args.integer("--im-id", 0)), d.obj_id, d.confidence,
                         d.pose, r.seconds});
  }
  if (!json_path.empty()) {
    json objects = json::array();
    for (const auto& f : files)
      objects.push_back({{"obj_id", f.obj_id}, {"forest", f.path}});
    const json out = {{"objects", objects},
                      {"calibration", args.str("--calibration")},
                      {"min_confidence", options.min_confidence},
                      {"ihf_options", ihfOptionsString(options.ihf)},
                      {"instances", instances},
                      {"proposals", r.proposals.size()},
                      {"regions", r.regions.boxes.size()},
                      {"registrations", r.registrations},
                      {"seconds", r.seconds},
                      {"seconds_proposals", r.seconds_proposals},
                      {"seconds_registration", r.seconds_registration},
                      {"seconds_suppression", r.seconds_suppression}};
    writeStringAtomically(json_path, out.dump(2) + "\n");
    std::printf("json: %s\n", json_path.c_str());
  }
  if (!csv_path.empty()) {
    bop::writeResultsCsv(csv_path, estimates);
    std::printf("bop csv: %s\n", csv_path.c_str());
  }
  if (!overlay.empty()) {
    apps::Overlay o;
    std::vector<apps::Silhouette> silhouettes;
    for (const auto& f : forests)
      silhouettes.push_back(apps::rendererSilhouette(f->renderer(K)));
    for (std::size_t i = 0; i < r.instances.size(); ++i) {
      const auto& d = r.instances[i];
      char label[160];
      std::snprintf(label, sizeof label, "obj %d %s %.2f", d.obj_id, d.name.c_str(), d.confidence);
      o.poses.push_back({d.pose, label, apps::overlayColour(i), 2});
      o.pose_silhouettes.push_back(silhouettes[std::size_t(d.object)]);
      o.shaded.push_back(i);
    }
    char title[160];
    std::snprintf(title, sizeof title, "hocp_detect: %zu instance(s), confidence >= %.2f%s", r.instances.size(),
                  options.min_confidence, calibration.fitted ? "" : " (uncalibrated: the score)");
    o.title = title;
    apps::writeOverlayPng(overlay, scene.depth, K, silhouettes.front(), o); // (forestFiles() gives at least one)
    std::printf("overlay: %s\n", overlay.c_str());
  }
  return 0;
}

} // namespace

int main(int argc, char** argv)
{
  return cli::run("hocp_detect", [&] {
    cli::CommandLine args("hocp_detect",
                          "usage: hocp_detect (--forests DIR | --forest F.ihf,...) (--depth D.png --camera CAM | "
                          "--scene S.pcd) [options]\n"
                          "Finds every instance of every object whose forest it is given in one depth image, without a "
                          "box: prints each with its confidence and pose, and can write them as JSON, a BOP results "
                          "CSV and an overlay.");
    declareFlags(args);
    return args.parse(argc, argv) ? detectInstances(args) : 0;
  });
}
