// hocp_bench: every registration method on every target of a BOP-format dataset, with the
// results files of doc/benchmark.md ("Results files"): summary.json, <method>.csv (BOP
// results format), pr_curves.png and summary.md, each written atomically.
#include <hocp/eval/bop.h>
#include <hocp/eval/method.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/report.h>
#include <hocp/eval/targets.h>
#include <hocp/render/atomic_file.h>
#include <hocp/render/pcl_conversions.h>

#include "cli.h"
#include "overlay.h"

#ifdef HOCP_BENCH_WITH_IHF
#include "ihf_methods.h"
#endif

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

using namespace hocp;
using namespace hocp::eval;
namespace fs = std::filesystem;

namespace {

void usage(std::ostream& os)
{
  os << "usage: hocp_bench --dataset DIR --out DIR --methods a,b,...\n"
        "                  [--models DIR] [--models-eval DIR] [--split NAME]\n"
        "                  [--objects 1,5] [--frames 3,8] [--max-targets N] [--seed N]\n"
        "                  [--pr-top-k K] [--forests DIR] [--ihf-options k=v,...] [--overlays N]\n"
        "                  [--overwrite]\n"
        "  Runs every method on every target (instances with visib_fract >= 0.1 in the\n"
        "  chosen frames, coarse box = bbox_obj +10% per side, seeded shift <= 5%) and\n"
        "  writes DIR/summary.json, DIR/<method>.csv, DIR/pr_curves.png, DIR/summary.md.\n"
        "  --models       meshes in mm (default DATASET/models); --models-eval: meshes for\n"
        "                 ADD/ADI (default DATASET/models_eval); models_info.json is read\n"
        "                 from the models folder\n"
        "  --split        BOP split folder (default test)\n"
        "  --pr-top-k     hypotheses per target pooled into the PR curve (default 1)\n"
        "  --forests DIR  trained forests (obj_XXXXXX.ihf) for the ihf methods\n"
        "  --ihf-options  inference options of the ihf methods, e.g. stride=6,psi1=0.95\n"
        "                 (see hocp::setIhfOption; ihf-k0 always uses iterations=0)\n"
        "  --overlays N   also DIR/overlays/<method>_scene<S>_im<I>_obj<O>.png for the first N\n"
        "                 targets of each method: ground truth white, the pose in colour,\n"
        "                 the error in the title (default 0: none)\n"
        "  --overwrite    replace the results of an earlier run in DIR (they are removed\n"
        "                 only once the new run has succeeded; nothing else is touched)\n"
        "  methods:";
  for (const auto& n : methodNames())
    os << ' ' << n;
#ifdef HOCP_BENCH_WITH_IHF
  os << " ihf-k0 ihf ihf+icp";
#endif
  os << "\n";
}

struct BadArgs : std::runtime_error {
  using std::runtime_error::runtime_error;
};

long long parseInt(const std::string& flag, const std::string& v, long long lo)
{
  std::size_t pos = 0;
  long long x = 0;
  try {
    x = std::stoll(v, &pos);
  }
  catch (const std::exception&) {
    pos = 0;
  }
  if (pos != v.size() || v.empty() || x < lo)
    throw BadArgs(flag + ": expected an integer >= " + std::to_string(lo) + ", got '" + v + "'");
  return x;
}

std::vector<int> parseIntList(const std::string& flag, const std::string& v)
{
  std::vector<int> out;
  for (const auto& s : cli::Args::splitList(v))
    out.push_back(int(parseInt(flag, s, 0)));
  if (out.empty())
    throw BadArgs(flag + ": expected a comma-separated list of integers, got '" + v + "'");
  return out;
}

struct Args {
  std::string dataset, out, models, models_eval, split = "test", forests, ihf_options;
  std::string command_line; ///< as given, saved beside the results
  std::vector<std::string> methods;
  TargetOptions targets;
  int pr_top_k = 1;
  std::size_t overlays = 0; ///< targets per method drawn under out/overlays
  bool overwrite = false;
};

Args parseArgs(int argc, char** argv)
{
  Args a;
  auto value = [&](int& i) -> std::string {
    if (i + 1 >= argc)
      throw BadArgs(std::string(argv[i]) + " needs a value");
    return argv[++i];
  };
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    if (f == "--help" || f == "-h") {
      usage(std::cout);
      std::exit(0);
    }
    else if (f == "--dataset")
      a.dataset = value(i);
    else if (f == "--out")
      a.out = value(i);
    else if (f == "--methods")
      a.methods = cli::Args::splitList(value(i));
    else if (f == "--models")
      a.models = value(i);
    else if (f == "--models-eval")
      a.models_eval = value(i);
    else if (f == "--split")
      a.split = value(i);
    else if (f == "--objects")
      a.targets.objects = parseIntList(f, value(i));
    else if (f == "--frames")
      a.targets.frames = parseIntList(f, value(i));
    else if (f == "--max-targets")
      a.targets.max_targets = std::size_t(parseInt(f, value(i), 1));
    else if (f == "--seed")
      a.targets.seed = std::uint64_t(parseInt(f, value(i), 0));
    else if (f == "--pr-top-k")
      a.pr_top_k = int(parseInt(f, value(i), 1));
    else if (f == "--forests")
      a.forests = value(i);
    else if (f == "--ihf-options")
      a.ihf_options = value(i);
    else if (f == "--overlays")
      a.overlays = std::size_t(parseInt(f, value(i), 0));
    else if (f == "--overwrite")
      a.overwrite = true;
    else
      throw BadArgs("unknown argument '" + f + "'");
  }
  if (a.dataset.empty())
    throw BadArgs("--dataset is required");
  if (a.out.empty())
    throw BadArgs("--out is required");
  if (a.methods.empty())
    throw BadArgs("--methods is required (a comma-separated list)");
  if (!fs::is_directory(a.dataset))
    throw BadArgs("--dataset: '" + a.dataset + "' is not a folder");
  if (a.models.empty())
    a.models = a.dataset + "/models";
  if (a.models_eval.empty())
    a.models_eval = a.dataset + "/models_eval";
  std::set<std::string> seen;
  for (const auto& m : a.methods)
    if (!seen.insert(m).second)
      throw BadArgs("--methods: '" + m + "' given twice");
  return a;
}

std::string hms(double s)
{
  if (!std::isfinite(s) || s < 0)
    return "?";
  const long t = long(std::lround(s));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  return buf;
}

struct ObjectData {
  ObjectModel model;
  ModelPoints eval_points;
};

// The files this tool writes in --out, and overlays/<method>_scene*.png.
bool isOurResult(const fs::path& p, bool in_overlays)
{
  const std::string n = p.filename().string();
  if (in_overlays) {
    if (p.extension() != ".png")
      return false;
    for (const auto& m : methodNames())
      if (n.rfind(m + "_scene", 0) == 0)
        return true;
    for (const char* m : {"ihf-k0", "ihf", "ihf+icp"})
      if (n.rfind(std::string(m) + "_scene", 0) == 0)
        return true;
    return false;
  }
  if (n == "summary.json" || n == "summary.md" || n == "pr_curves.png" || n == "command.txt")
    return true;
  if (p.extension() != ".csv")
    return false;
  const std::string stem = p.stem().string();
  for (const auto& m : methodNames())
    if (stem == m)
      return true;
  return stem == "ihf-k0" || stem == "ihf" || stem == "ihf+icp";
}

/** A folder inside --out that collects a run's results; commit() moves them to their
 *  real names, the destructor removes what was not committed (and an --out it created). */
class Staging {
public:
  explicit Staging(const std::string& out) : out_(out)
  {
    created_out_ = !fs::exists(out_);
    fs::create_directories(out_);
    dir_ = out_ / ".hocp_bench.partial";
    fs::remove_all(dir_); // left by a killed run
    fs::create_directories(dir_);
  }
  ~Staging()
  {
    std::error_code ec;
    fs::remove_all(dir_, ec);
    if (!committed_ && created_out_ && fs::is_empty(out_, ec))
      fs::remove(out_, ec);
  }
  const fs::path& dir() const { return dir_; }

  /** Removes the results of an earlier run (only files this tool writes, so that no stale
   *  <method>.csv sits beside a summary that does not list it), then moves the new ones in. */
  void commit(bool overwrite)
  {
    const fs::path ov = out_ / "overlays";
    if (overwrite) {
      for (const auto& e : fs::directory_iterator(out_))
        if (e.is_regular_file() && isOurResult(e.path(), false))
          fs::remove(e.path());
      if (fs::is_directory(ov))
        for (const auto& e : fs::directory_iterator(ov))
          if (e.is_regular_file() && isOurResult(e.path(), true))
            fs::remove(e.path());
    }
    if (fs::is_directory(dir_ / "overlays")) {
      fs::create_directories(ov);
      for (const auto& e : fs::directory_iterator(dir_ / "overlays"))
        fs::rename(e.path(), ov / e.path().filename());
    }
    // summary.json last: a reader that sees it sees the whole set.
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir_))
      if (e.is_regular_file() && e.path().filename() != "summary.json")
        files.push_back(e.path());
    files.push_back(dir_ / "summary.json");
    for (const auto& f : files)
      fs::rename(f, out_ / f.filename());
    committed_ = true;
  }

private:
  fs::path out_, dir_;
  bool created_out_ = false, committed_ = false;
};

int run(const Args& args)
{
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();

  // Output folder: refuse to mix results with an earlier run.
  if (fs::exists(args.out)) {
    if (!fs::is_directory(args.out))
      throw Error("--out: '" + args.out + "' exists and is not a folder");
    if (!fs::is_empty(args.out) && !args.overwrite)
      throw Error("--out: '" + args.out +
                  "' is not empty (pass --overwrite to replace its results)");
  }

  // Methods first: an unknown name fails before any work.
#ifdef HOCP_BENCH_WITH_IHF
  IhfOptions ihf_options;
  setIhfOptions(ihf_options, args.ihf_options);
  apps::registerIhfMethods(std::make_shared<apps::ForestSource>(args.forests), ihf_options);
#else
  if (!args.forests.empty() || !args.ihf_options.empty())
    throw Error("--forests/--ihf-options: this build has no ihf methods");
#endif
  std::vector<std::unique_ptr<RegistrationMethod>> methods;
  for (const auto& n : args.methods)
    methods.push_back(createMethod(n));

  const std::string info_path = args.models + "/models_info.json";
  const auto info = bop::readModelsInfo(info_path);
  const auto scenes = bop::readSplit(args.dataset, args.split);
  if (scenes.empty())
    throw Error("no scenes under '" + args.dataset + "/" + args.split + "'");
  for (int obj : args.targets.objects)
    if (!info.count(obj))
      throw Error("--objects: object " + std::to_string(obj) + " is not in " + info_path);
  const std::vector<Target> targets = selectTargets(scenes, args.targets);
  if (targets.empty())
    throw Error("no targets: no instance with visib_fract >= " +
                std::to_string(args.targets.min_visib_fract) +
                " among the chosen objects and frames");
  std::printf("hocp_bench: %zu scenes, %zu targets, %zu methods\n", scenes.size(),
              targets.size(), methods.size());

  // Every input is read and checked before any work and before anything is written:
  // depth images and model files first (cheap), then the meshes, then every method is
  // prepared (forests loaded, PPF models trained).
  std::map<int, const bop::Scene*> scene_by_id;
  for (const auto& s : scenes)
    scene_by_id[s.scene_id] = &s;
  for (const auto& t : targets) {
    if (!info.count(t.obj_id))
      throw Error("object " + std::to_string(t.obj_id) + " (" + scene_by_id.at(t.scene_id)->dir +
                  "/scene_gt.json [" + std::to_string(t.im_id) + "]) is not in " + info_path);
    for (const std::string& dir : {args.models, args.models_eval}) {
      const std::string path = bop::modelPath(dir, t.obj_id);
      if (!fs::exists(path))
        throw Error("object " + std::to_string(t.obj_id) + " (" + scene_by_id.at(t.scene_id)->dir +
                    "/scene_gt.json [" + std::to_string(t.im_id) + "]) has no model: '" + path +
                    "' does not exist");
    }
  }
  std::map<std::pair<int, int>, DepthImage> depths;
  for (const auto& t : targets) {
    const auto key = std::make_pair(t.scene_id, t.im_id);
    if (!depths.count(key))
      depths[key] = bop::readFrameDepth(*scene_by_id.at(t.scene_id), t.im_id);
  }

  // Objects. Meshes are read as millimetres (BOP's unit); the models_info.json diameters
  // catch a model stored in another unit.
  std::map<int, ObjectData> objects;
  for (const auto& t : targets) {
    if (objects.count(t.obj_id))
      continue;
    const bop::ObjectInfo& oi = info.at(t.obj_id);
    const std::string model_path = bop::modelPath(args.models, t.obj_id);
    const std::string eval_path = bop::modelPath(args.models_eval, t.obj_id);
    Mesh mesh = loadMesh(model_path, LengthUnit::Millimetres);
    bop::checkModelDiameter(model_path, mesh.diameter(), info_path, oi.diameter);
    Mesh eval_mesh = loadMesh(eval_path, LengthUnit::Millimetres);
    bop::checkModelDiameter(eval_path, eval_mesh.diameter(), info_path, oi.diameter);
    ObjectData od;
    od.model = makeObjectModel(t.obj_id, std::move(mesh), oi.diameter, oi.symmetric);
    od.eval_points = ModelPoints(eval_mesh.vertices);
    objects.emplace(t.obj_id, std::move(od));
  }

  // Crops, shared by every method.
  std::vector<pcl::PointCloud<pcl::PointXYZ>::ConstPtr> crops;
  for (const auto& t : targets) {
    const bop::Frame& f = scene_by_id.at(t.scene_id)->frames.at(t.im_id);
    crops.push_back(depthToCloud(depths.at({t.scene_id, t.im_id}), f.K, t.box));
  }

  std::vector<std::map<int, double>> train_seconds(methods.size());
  for (std::size_t mi = 0; mi < methods.size(); ++mi)
    for (auto& [id, od] : objects) {
      const std::string& name = args.methods[mi];
      std::printf("[%s] preparing object %d ...\n", name.c_str(), id);
      std::fflush(stdout);
      try {
        train_seconds[mi][id] = methods[mi]->prepare(od.model);
      }
      catch (const std::exception& e) {
        throw Error("method " + name + ", object " + std::to_string(id) + ": " + e.what());
      }
      std::printf("[%s] object %d prepared in %.2f s\n", name.c_str(), id, train_seconds[mi][id]);
    }

  // Results go to a staging folder inside --out and are moved to their real names only
  // when the run is complete: a failing run leaves the results of an earlier one intact.
  Staging staging(args.out);
  const fs::path stage = staging.dir();
  if (args.overlays > 0)
    fs::create_directories(stage / "overlays");
  std::vector<MethodSummary> summaries;
  for (std::size_t mi = 0; mi < methods.size(); ++mi) {
    RegistrationMethod& method = *methods[mi];
    const std::string name = args.methods[mi];
    std::vector<TargetRecord> records;
    std::set<std::string> overlay_names;
    const auto t_method = Clock::now();
    for (std::size_t ti = 0; ti < targets.size(); ++ti) {
      const Target& t = targets[ti];
      const ObjectData& od = objects.at(t.obj_id);
      const bop::Frame& f = scene_by_id.at(t.scene_id)->frames.at(t.im_id);
      MethodInput in;
      in.depth = &depths.at({t.scene_id, t.im_id});
      in.K = f.K;
      in.box = t.box;
      in.crop = crops[ti];
      in.model = &od.model;
      TargetRecord rec;
      rec.target = t;
      rec.diameter = od.model.diameter;
      rec.result = method.estimate(in);
      rec.error = rec.result.ok
                      ? od.eval_points.error(t.gt_pose, rec.result.pose, od.model.symmetric)
                      : std::numeric_limits<double>::infinity();
      for (const auto& h : rec.result.hypotheses)
        rec.hyp_errors.push_back(
            od.eval_points.error(t.gt_pose, h.pose, od.model.symmetric));
      const double elapsed =
          std::chrono::duration<double>(Clock::now() - t_method).count();
      const double eta = elapsed / double(ti + 1) * double(targets.size() - ti - 1);
      if (rec.result.ok)
        std::printf("[%s] %zu/%zu scene %d im %d obj %d: err %.3f diam (%s), %.2f s, "
                    "ETA %s\n",
                    name.c_str(), ti + 1, targets.size(), t.scene_id, t.im_id, t.obj_id,
                    rec.error / rec.diameter,
                    isCorrect(rec.error, rec.diameter, 0.10) ? "ok" : "wrong",
                    rec.result.seconds, hms(eta).c_str());
      else
        std::printf("[%s] %zu/%zu scene %d im %d obj %d: failed (%s), %.2f s, ETA %s\n",
                    name.c_str(), ti + 1, targets.size(), t.scene_id, t.im_id, t.obj_id,
                    rec.result.error.c_str(), rec.result.seconds, hms(eta).c_str());
      std::fflush(stdout);
      if (ti < args.overlays) {
        apps::Overlay o;
        o.box = t.box;
        o.ground_truth = t.gt_pose;
        char title[512];
        if (rec.result.ok) {
          o.poses.push_back({rec.result.pose, name, apps::overlayColour(mi), 2});
          std::snprintf(title, sizeof title, "%s scene %d im %d obj %d: err %.3f diam (%s), score %.3f, %.0f ms",
                        name.c_str(), t.scene_id, t.im_id, t.obj_id, rec.error / rec.diameter,
                        isCorrect(rec.error, rec.diameter, 0.10) ? "ok" : "wrong", rec.result.score,
                        rec.result.seconds * 1e3);
        }
        else
          std::snprintf(title, sizeof title, "%s scene %d im %d obj %d: failed (%s)", name.c_str(), t.scene_id,
                        t.im_id, t.obj_id, rec.result.error.c_str());
        o.title = title;
        std::string file = name + "_scene" + std::to_string(t.scene_id) + "_im" + std::to_string(t.im_id) +
                           "_obj" + std::to_string(t.obj_id);
        if (!overlay_names.insert(file).second) // a second instance of the object in the frame
          file += "_inst" + std::to_string(t.instance);
        file += ".png";
        apps::writeOverlayPng((stage / "overlays" / file).string(), *in.depth, f.K,
                              apps::objectSilhouette(od.model.mesh, f.K), o);
      }
      records.push_back(std::move(rec));
    }
    writeBopCsv((stage / (name + ".csv")).string(), records);
    MethodSummary s = summarize(name, records, args.pr_top_k);
    s.train_seconds = train_seconds[mi];
    std::printf("[%s] recall@0.10 %.3f, recall@0.08 %.3f, F1@0.08 %.3f, median %.0f ms, "
                "p90 %.0f ms, %d failed\n",
                name.c_str(), s.all.recall_010, s.all.recall_008, s.all.f1_008,
                s.all.ms_median, s.all.ms_p90, s.failures);
    summaries.push_back(std::move(s));
  }

  writeSummaryJson((stage / "summary.json").string(), args.dataset, int(targets.size()), summaries);
  writeSummaryMarkdown((stage / "summary.md").string(), args.dataset, int(targets.size()),
                       summaries);
  writePrCurvesPng((stage / "pr_curves.png").string(), summaries);
  writeStringAtomically((stage / "command.txt").string(), args.command_line + "\n"); // how to rerun it
  staging.commit(args.overwrite);
  if (args.overlays > 0)
    std::printf("hocp_bench: overlays of the first %zu targets per method in %s/overlays\n", args.overlays,
                args.out.c_str());
  std::printf("hocp_bench: wrote %s/{summary.json,summary.md,pr_curves.png,command.txt,<method>.csv} in %s\n",
              args.out.c_str(),
              hms(std::chrono::duration<double>(Clock::now() - t_start).count()).c_str());
  return 0;
}

} // namespace

int main(int argc, char** argv)
{
  Args args;
  try {
    args = parseArgs(argc, argv);
    for (int i = 0; i < argc; ++i)
      args.command_line += (i ? " " : "") + std::string(argv[i]);
  }
  catch (const BadArgs& e) {
    std::cerr << "hocp_bench: " << e.what() << "\n";
    usage(std::cerr);
    return 2;
  }
  try {
    return run(args);
  }
  catch (const std::exception& e) {
    std::cerr << "hocp_bench: error: " << e.what() << "\n";
    return 1;
  }
}
