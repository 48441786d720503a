// hocp_detect: every instance of every known object in one depth image, without a box
// (issue 19): prints each instance (object, confidence, pose) and can write them as JSON,
// as a BOP results CSV and as an overlay with each instance in its colour.
#include "cli.h"
#include "inputs.h"
#include "overlay.h"
#include "scene_input.h"

#include <hocp/detection/detector.h>
#include <hocp/detection/evaluation.h>
#include <hocp/eval/bop.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/targets.h>
#include <hocp/core/atomic_file.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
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
      .number("min-confidence", "P", "instances below this confidence are not returned (default 0.8)")
      .text("ihf-options", "k=v,...", "the forest's inference options per proposal (default iterations=0)")
      .section("a dataset instead of one image (the localization and detection tasks)")
      .text("dataset", "DIR",
            "a BOP dataset (hocp_make_dataset): every image of --frames, each instance matched to the ground truth "
            "(ADD, ADI for symmetric objects, <= 0.1 diameter); writes --out DIR/records.jsonl and summary.json")
      .text("frames", "tune|check|all", "the images of --dataset (default all; tune: image id < 300, check: the rest)")
      .text("out", "DIR", "where --dataset writes its records and summary (created; refused if it holds them)")
      .text("fit-calibration", "FILE.json", "with --dataset: fit the score calibration on its images and write it")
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

int detectInstances(const cli::CommandLine& args)
{
  // Every file this run would write, checked before any work.
  const std::string json_path = args.str("--json"), csv_path = args.str("--bop-csv"), overlay = args.str("--overlay");
  apps::checkOutputFiles({json_path, csv_path, overlay}, args.has("--overwrite"));
  for (const char* f : {"--frames", "--out", "--fit-calibration"})
    if (args.has(f))
      throw std::invalid_argument(std::string(f) + " goes with --dataset");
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
              "proposals %.3f s, registration %.3f s (forest %.3f s, pool refinement %.3f s), suppression %.3f s)%s\n",
              r.instances.size(), files.size(), r.seconds, r.proposals.size(), r.regions.boxes.size(), r.registrations,
              r.seconds_proposals, r.seconds_registration, r.seconds_forest, r.seconds_refine, r.seconds_suppression,
              calibration.fitted ? "" : "; uncalibrated: the confidence is the score");
  json instances = json::array();
  std::vector<bop::Estimate> estimates;
  for (const auto& d : r.instances) {
    const Eigen::Vector3d t = d.pose.translation();
    std::printf("  obj %d (%s): confidence %.3f, score %.3f, t = (%.4f, %.4f, %.4f) m, %d pixels explained\n", d.obj_id,
                std::filesystem::path(d.name).stem().c_str(), d.confidence, d.score, t.x(), t.y(), t.z(),
                d.explained_pixels);
    const Box& b = d.explained_box;
    instances.push_back({{"obj_id", d.obj_id},
                         {"name", d.name},
                         {"confidence", d.confidence},
                         {"calibrated", d.calibrated},
                         {"score", d.score},
                         {"pose", apps::poseRows(d.pose)},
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
                      {"seconds_forest", r.seconds_forest},
                      {"seconds_refine", r.seconds_refine},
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
      std::snprintf(label, sizeof label, "obj %d %s %.2f", d.obj_id, std::filesystem::path(d.name).stem().c_str(),
                    d.confidence);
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

/** One object of a dataset run: its points for the error, and whether the error is ADI. */
struct EvalObject {
  eval::ModelPoints points;
  double diameter = 0;
  bool symmetric = false;
};

/** Every estimate of a run, judged: what the reliability diagram and the calibration fit read. */
struct Judged {
  std::vector<double> confidences, scores;
  std::vector<bool> right; ///< matched to an annotated instance (matchEstimates())
};
Judged judge(const std::vector<ImageEstimates>& images)
{
  Judged j;
  for (const auto& im : images) {
    const std::vector<int> match = matchEstimates(im);
    for (std::size_t e = 0; e < im.estimates.size(); ++e) {
      j.confidences.push_back(im.estimates[e].confidence);
      j.scores.push_back(im.estimates[e].score);
      j.right.push_back(match[e] >= 0);
    }
  }
  return j;
}

/** Precision and recall of the detection task at every threshold 0, 0.05, ..., 1. */
json detectionCurve(const std::vector<ImageEstimates>& images)
{
  json curve = json::array();
  for (int k = 0; k <= 20; ++k) {
    const DetectionPoint p = detectionAt(images, 0.05 * k);
    curve.push_back({{"threshold", p.threshold},
                     {"precision", p.precision()},
                     {"recall", p.recall()},
                     {"true_positives", p.true_positives},
                     {"false_positives", p.false_positives}});
  }
  return curve;
}

json summaryJson(const std::vector<ImageEstimates>& images, double min_confidence, bool calibrated)
{
  const LocalizationStats loc = localizationStats(images);
  const DetectionPoint at = detectionAt(images, min_confidence);
  const auto frac = [](const std::pair<int, int>& p) { return p.second ? json(double(p.first) / p.second) : json(); };
  json per_object = json::object();
  for (const auto& [obj, p] : loc.per_object)
    per_object[std::to_string(obj)] = {{"recall_0.10", frac(p)}, {"targets", p.second}};
  std::vector<double> seconds;
  for (const auto& im : images)
    seconds.push_back(im.seconds);
  json out = {
      {"images", images.size()},
      {"targets", loc.targets},
      {"localization",
       {{"recall_0.10", loc.recall()},
        {"recall_0.10_visib", {frac(loc.per_visibility[0]), frac(loc.per_visibility[1]), frac(loc.per_visibility[2])}},
        {"visib_bins", {"<0.5", "0.5-0.8", ">=0.8"}},
        {"per_object", per_object}}},
      {"detection",
       {{"min_confidence", min_confidence},
        {"precision", at.precision()},
        {"recall", at.recall()},
        {"true_positives", at.true_positives},
        {"false_positives", at.false_positives},
        {"threshold_for_precision_0.95", thresholdForPrecision(images, 0.95)}}},
      {"detection_curve", detectionCurve(images)},
      {"seconds_per_image", {{"median", eval::median(seconds)}, {"p90", eval::percentile(seconds, 90)}}},
      {"calibrated", calibrated}};
  if (calibrated) {
    const Judged judged = judge(images);
    json bins = json::array();
    for (const auto& b : reliabilityDiagram(judged.confidences, judged.right, 10))
      bins.push_back({{"lower", b.lower},
                      {"upper", b.upper},
                      {"count", b.count},
                      {"predicted", b.mean_predicted},
                      {"observed", b.observed}});
    out["reliability"] = bins;
  }
  return out;
}

/** --dataset: every image of the frames, its instances matched to the ground truth. */
int detectDataset(const cli::CommandLine& args)
{
  for (const char* f : {"--depth", "--scene", "--camera", "--json", "--bop-csv", "--overlay", "--scene-id", "--im-id"})
    if (args.has(f))
      throw std::invalid_argument(std::string(f) + " is for one image; --dataset reads its own");
  const std::string dataset = args.str("--dataset"), out = args.required("--out");
  const std::string frames = args.str("--frames", "all");
  if (frames != "tune" && frames != "check" && frames != "all")
    throw std::invalid_argument("--frames takes tune, check or all, not '" + frames + "'");
  const std::string records_path = out + "/records.jsonl", summary_path = out + "/summary.json";
  const std::string calibration_out = args.str("--fit-calibration");
  apps::checkOutputFiles({calibration_out}, args.has("--overwrite"));
  // (--out itself is made when the run starts: only its files must not exist.)
  for (const std::string& f : {records_path, summary_path})
    if (std::filesystem::exists(f) && !args.has("--overwrite"))
      throw std::invalid_argument("'" + f + "' exists (use --overwrite to replace it)");

  DetectorOptions options;
  setIhfOptions(options.ihf, args.str("--ihf-options"));
  options.min_confidence = args.num("--min-confidence", options.min_confidence);
  const double reported_threshold = options.min_confidence;
  options.min_confidence = -1; // every instance is recorded; the threshold is applied in the summary
  ScoreCalibration calibration;
  if (args.has("--calibration"))
    calibration = ScoreCalibration::load(args.str("--calibration"));
  const auto info = bop::readModelsInfo(dataset + "/models/models_info.json"); // as hocp_bench reads it
  const std::vector<bop::Scene> scenes = bop::readSplit(dataset, "test");
  std::vector<std::pair<const bop::Scene*, int>> images;
  for (const auto& sc : scenes)
    for (const auto& [im_id, frame] : sc.frames)
      if (frames == "all" || (frames == "tune") == (im_id < eval::kFirstCheckImageId))
        images.push_back({&sc, im_id});
  if (images.empty())
    throw Error("--dataset '" + dataset + "' has no " + frames + " frames");

  Detector detector(options);
  std::map<int, EvalObject> objects;
  for (const auto& f : forestFiles(args)) {
    detector.addObject(f.obj_id, IhfModel::load(f.path), calibration);
    const auto it = info.find(f.obj_id);
    if (it == info.end())
      throw Error("object " + std::to_string(f.obj_id) + " (" + f.path + ") is not in " + dataset +
                  "/models/models_info.json");
    EvalObject& o = objects[f.obj_id];
    o.points = eval::ModelPoints(
        loadMesh(bop::modelPath(dataset + "/models_eval", f.obj_id), LengthUnit::Millimetres).vertices);
    o.diameter = it->second.diameter;
    o.symmetric = it->second.symmetric;
  }
  std::filesystem::create_directories(out);

  std::vector<ImageEstimates> results;
  std::string records;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < images.size(); ++i) {
    const bop::Scene& sc = *images[i].first;
    const bop::Frame& frame = sc.frames.at(images[i].second);
    const DetectionResult r = detector.detect(bop::readFrameDepth(sc, frame.im_id), frame.K);
    ImageEstimates im;
    im.scene_id = sc.scene_id;
    im.im_id = frame.im_id;
    im.seconds = r.seconds;
    json truth = json::array(), estimates = json::array();
    for (std::size_t g = 0; g < frame.gt.size(); ++g) {
      const double visib = g < frame.info.size() ? frame.info[g].visib_fract : 0.0;
      im.truth.push_back({frame.gt[g].obj_id, visib});
      truth.push_back({{"obj_id", frame.gt[g].obj_id}, {"visib_fract", visib}});
    }
    for (const auto& d : r.instances) {
      ImageEstimates::Estimate e{d.obj_id, d.confidence, d.score, {}};
      json errors = json::array();
      for (std::size_t g = 0; g < frame.gt.size(); ++g) {
        const EvalObject& o = objects.at(d.obj_id);
        const double err = frame.gt[g].obj_id == d.obj_id
                               ? o.points.error(frame.gt[g].pose, d.pose, o.symmetric) / o.diameter
                               : std::numeric_limits<double>::infinity();
        e.errors.push_back(err);
        errors.push_back(std::isfinite(err) ? json(err) : json());
      }
      im.estimates.push_back(e);
      estimates.push_back({{"obj_id", d.obj_id},
                           {"confidence", d.confidence},
                           {"score", d.score},
                           {"pose", apps::poseRows(d.pose)},
                           {"errors", errors},
                           {"round", d.round}});
    }
    // Whether the localization task finds each instance: what paired comparisons read.
    const std::vector<bool> found = localizationFound(im);
    for (std::size_t g = 0; g < found.size(); ++g)
      truth[g]["found"] = bool(found[g]);
    records += json{{"scene_id", im.scene_id},
                    {"im_id", im.im_id},
                    {"seconds", r.seconds},
                    {"seconds_proposals", r.seconds_proposals},
                    {"seconds_forest", r.seconds_forest},
                    {"seconds_refine", r.seconds_refine},
                    {"seconds_suppression", r.seconds_suppression},
                    {"registrations", r.registrations},
                    {"proposals", r.proposals.size()},
                    {"truth", truth},
                    {"estimates", estimates}}
                   .dump(-1, ' ', false, json::error_handler_t::replace) +
               "\n";
    results.push_back(std::move(im));
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "[%zu/%zu] scene %d image %d: %zu instances above %.2f of %zu, %.2f s; ETA %.0f s\n", i + 1, images.size(),
        sc.scene_id, frame.im_id,
        std::size_t(std::count_if(r.instances.begin(), r.instances.end(),
                                  [&](const DetectedInstance& d) { return d.confidence >= reported_threshold; })),
        reported_threshold, r.instances.size(), r.seconds, elapsed / double(i + 1) * double(images.size() - i - 1));
    std::fflush(stdout);
  }
  writeStringAtomically(records_path, records);
  json summary = summaryJson(results, reported_threshold, calibration.fitted);
  summary["dataset"] = dataset;
  summary["frames"] = frames;
  summary["ihf_options"] = ihfOptionsString(options.ihf);
  summary["calibration"] = args.str("--calibration");
  writeStringAtomically(summary_path, summary.dump(2) + "\n");
  const auto& loc = summary["localization"];
  const auto& det = summary["detection"];
  std::printf("localization recall_0.10 %.3f over %d targets; detection at confidence >= %.2f: precision %.3f, recall "
              "%.3f (%d false instances); precision 0.95 from %.3f; %.2f s per image (median)\n",
              loc["recall_0.10"].get<double>(), summary["targets"].get<int>(), reported_threshold,
              det["precision"].get<double>(), det["recall"].get<double>(), det["false_positives"].get<int>(),
              det["threshold_for_precision_0.95"].get<double>(), summary["seconds_per_image"]["median"].get<double>());
  std::printf("records: %s\nsummary: %s\n", records_path.c_str(), summary_path.c_str());
  if (!calibration_out.empty()) {
    const Judged judged = judge(results);
    ScoreCalibration fit = fitScoreCalibration(judged.scores, judged.right);
    fit.source = dataset + ", " + frames + " frames, " + std::to_string(results.size()) + " images";
    fit.save(calibration_out);
    std::printf("calibration: %s (p = 1 / (1 + exp(-(%.3f score %+.3f))), %d instances)\n", calibration_out.c_str(),
                fit.slope, fit.offset, fit.samples);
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
    if (!args.parse(argc, argv))
      return 0;
    return args.has("--dataset") ? detectDataset(args) : detectInstances(args);
  });
}
