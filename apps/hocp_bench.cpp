// hocp_bench: every registration method on every target of a BOP-format dataset, with the
// results files of doc/benchmark.md ("Results files"): summary.json, <method>.csv (BOP
// results format), pr_curves.png and summary.md, each written atomically. Finished targets
// go to a progress log as the run goes, so that a stopped run continues with --resume.
#include <hocp/eval/bop.h>
#include <hocp/core/stopwatch.h>
#include <hocp/eval/method.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/progress.h>
#include <hocp/eval/report.h>
#include <hocp/eval/targets.h>
#include <hocp/core/atomic_file.h>
#include <hocp/render/pcl_conversions.h>

#include "build_id.h"
#include "cli.h"
#include "overlay.h"

#include <hocp/eval/detect_method.h>
#include <hocp/eval/ihf_methods.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <fstream>
#include <mutex>
#include <thread>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

using namespace hocp;
using namespace hocp::eval;
namespace fs = std::filesystem;

namespace {

void declareFlags(cli::CommandLine& cl)
{
  std::string methods = "methods (a method's settings follow its name: pcl-ppf+icp:rot=20:cap=400; doc/eval.md):";
  for (const auto& n : methodNames())
    methods += ' ' + n;
  methods += " ihf-k0 ihf ihf+icp ihf+refine detect";
  cl.section("the targets")
      .text("dataset", "DIR", "the BOP dataset (hocp_make_dataset)")
      .text("task", "registration|localization",
            "registration (default): each method gets the target's coarse box; localization: the whole image and "
            "the object to find, as BOP's localization task (only the methods that need no box: detect and the "
            "PPF, FPFH baselines)")
      .text("models", "DIR", "meshes in mm (default DATASET/models); models_info.json is read from it")
      .text("models-eval", "DIR", "meshes for ADD/ADI (default DATASET/models_eval)")
      .text("split", "NAME", "BOP split folder (default test)")
      .text("objects", "1,5,...", "object ids (default: all)")
      .text("frames", "tune|check|all|3,8,...",
            "image ids, or tune (ids < 300: where defaults are chosen), check (ids >= 300: where results are "
            "reported) or all (default)")
      .numbers("depth-range", "MIN,MAX",
               "keep targets whose ground-truth depth (z, mm) is in [MIN, MAX]; the paper's protocol is 715,785")
      .integer("max-targets", "N", "at most N targets, drawn with --seed (default: all)")
      .integer("seed", "N", "seed of the target draw and of the box shifts (default 0)")
      .section("the methods")
      .text("methods", "a,b,...", "the methods run on every target (names below)")
      .text("forests", "DIR", "trained forests (obj_XXXXXX.ihf) for the ihf methods")
      .text("ihf-options", "k=v,...",
            "inference options of the ihf methods, e.g. stride=6,psi1=0.95 (keys below; ihf-k0 always uses "
            "iterations=0)")
      .number("box-margin", "M",
              "what the methods that score a pool (the +refine ones) are told of the boxes: the object's whole "
              "projection enlarged by M of its size on each side (default: the margin the boxes are made with, "
              "0.1); -1 tells them nothing of the object's extent")
      .section("the run")
      .integer("jobs", "N",
               "targets in parallel on N threads (default 1); each estimate still runs on one thread, and methods "
               "that cannot share a process with themselves (fpfh-sac+icp) run one at a time, outside their timing")
      .text("shard", "I/N",
            "only the targets whose index % N == I (0 <= I < N); --merge joins the shards' folders into the files "
            "one run would write")
      .text("time-reference", "NAME",
            "the method whose time on the same target the others' times are divided by (default ihf when it "
            "runs, else none)")
      .integer("pr-top-k", "K", "hypotheses per target pooled into the PR curve (default 1)")
      .section("output")
      .text("out", "DIR", "the results folder")
      .integer("overlays", "N",
               "also DIR/overlays/<method>_scene<S>_im<I>_obj<O>.png for the first N targets of each method: "
               "ground truth white, the pose in colour, the error in the title (default 0: none)")
      .flag("overwrite", "replace the results of an earlier run in DIR (they are removed only once the new run has "
                         "succeeded; nothing else is touched)")
      .flag("resume", "continue the run that was stopped in DIR (killed, out of time, or a target that failed): the "
                      "targets it finished are kept, the others run; the same arguments are needed (--jobs may differ)")
      .words("merge", "OUT DIR...",
             "join the shard folders DIR... into OUT; with --methods it keeps only those (every shard must have "
             "run them; shards may have run more)")
      .epilogue(methods + "\n--ihf-options keys, with their defaults: " + ihfOptionsString(IhfOptions{}));
}

using BadArgs = cli::UsageError;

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
  for (const auto& s : cli::splitList(v))
    out.push_back(int(parseInt(flag, s, 0)));
  if (out.empty())
    throw BadArgs(flag + ": expected a comma-separated list of integers, got '" + v + "'");
  return out;
}

struct Args {
  std::string dataset, out, models, models_eval, split = "test", forests, ihf_options;
  std::string command_line;  ///< as given, saved beside the results
  bool localization = false; ///< --task localization: the whole image instead of the box
  std::vector<std::string> methods;
  TargetOptions targets;
  std::string frames = "all"; ///< as given (the selection's description)
  std::string depth_range;    ///< as given
  std::string time_reference; ///< empty: ihf if it runs
  int pr_top_k = 1;
  double box_margin = TargetOptions{}.enlarge; ///< what the methods are told of the boxes (MethodInput)
  int jobs = 1;
  int shard_index = 0, shard_count = 1;
  std::size_t overlays = 0; ///< targets per method drawn under out/overlays
  bool overwrite = false;
  bool resume = false;                 ///< continue the run stopped in out
  std::vector<std::string> merge_dirs; ///< --merge: the shard folders (out is OUT)
};

/** The arguments, checked; nullopt when --help or --version was answered. */
std::optional<Args> parseArgs(int argc, char** argv)
{
  cli::CommandLine cl("hocp_bench",
                      "usage: hocp_bench --dataset DIR --out DIR --methods a,b,... [options]\n"
                      "       hocp_bench --merge OUT DIR... [--methods a,b,...] [--overwrite]\n"
                      "Runs every method on every target (instances with visib_fract >= 0.1 in the chosen frames, "
                      "coarse box = bbox_obj +10% per side, seeded shift <= 5%), the methods interleaved: each "
                      "target by every method in turn, the order rotating from target to target. Writes "
                      "DIR/records.jsonl (every target of every method, full precision), DIR/run.json, "
                      "DIR/summary.json, DIR/<method>.csv, DIR/pr_curves.png, DIR/summary.md.");
  declareFlags(cl);
  if (!cl.parse(argc, argv))
    return std::nullopt;
  Args a;
  const auto positive = [&](const std::string& flag, long long fallback, long long lo) {
    const long long v = cl.integer(flag, fallback);
    if (v < lo)
      throw BadArgs("--" + flag + ": expected an integer >= " + std::to_string(lo) + ", got " + std::to_string(v));
    return v;
  };
  const std::vector<std::string> given = cl.given(); // the flags, for --merge
  if (cl.has("merge")) {
    const auto words = cl.wordList("merge");
    if (words.size() < 2)
      throw BadArgs("--merge OUT DIR...: give the shard folders after OUT");
    a.out = words.front();
    a.merge_dirs.assign(words.begin() + 1, words.end());
  }
  a.dataset = cl.str("dataset");
  if (!cl.has("merge"))
    a.out = cl.str("out");
  a.methods = cli::splitList(cl.str("methods"));
  a.models = cl.str("models");
  a.models_eval = cl.str("models-eval");
  a.split = cl.str("split", a.split);
  if (cl.has("objects"))
    a.targets.objects = parseIntList("--objects", cl.str("objects"));
  if (cl.has("frames")) {
    a.frames = cl.str("frames");
    if (a.frames == "tune")
      a.targets.half = FrameHalf::Tune;
    else if (a.frames == "check")
      a.targets.half = FrameHalf::Check;
    else if (a.frames != "all")
      a.targets.frames = parseIntList("--frames", a.frames);
  }
  if (cl.has("depth-range")) {
    a.depth_range = cl.str("depth-range");
    const auto v = cl.list("depth-range", {});
    if (v.size() != 2 || !(v[0] > 0 && v[1] > v[0]))
      throw BadArgs("--depth-range: expected MIN,MAX in mm with 0 < MIN < MAX, got '" + a.depth_range + "'");
    a.targets.min_depth = v[0] / 1000.0;
    a.targets.max_depth = v[1] / 1000.0;
  }
  if (cl.has("max-targets"))
    a.targets.max_targets = std::size_t(positive("max-targets", 1, 1));
  a.targets.seed = std::uint64_t(positive("seed", (long long)(a.targets.seed), 0));
  a.pr_top_k = int(positive("pr-top-k", a.pr_top_k, 1));
  a.time_reference = cl.str("time-reference");
  a.jobs = int(positive("jobs", a.jobs, 1));
  if (a.jobs > 256)
    throw BadArgs("--jobs: at most 256, got " + std::to_string(a.jobs));
  if (cl.has("shard")) {
    const std::string v = cl.str("shard");
    const std::size_t slash = v.find('/');
    if (slash == std::string::npos)
      throw BadArgs("--shard: expected I/N (0 <= I < N), got '" + v + "'");
    a.shard_index = int(parseInt("--shard", v.substr(0, slash), 0));
    a.shard_count = int(parseInt("--shard", v.substr(slash + 1), 1));
    if (a.shard_index >= a.shard_count)
      throw BadArgs("--shard: expected I/N with 0 <= I < N, got '" + v + "'");
  }
  a.forests = cl.str("forests");
  a.ihf_options = cl.str("ihf-options");
  const std::string task = cl.str("task", "registration");
  if (task != "registration" && task != "localization")
    throw BadArgs("--task: expected registration or localization, got '" + task + "'");
  a.localization = task == "localization";
  if (a.localization && cl.has("box-margin"))
    throw BadArgs("--box-margin: the localization task gives the methods no box");
  if (a.localization)
    a.box_margin = -1; // the whole image says nothing of the object's extent
  a.box_margin = cl.num("box-margin", a.box_margin);
  if (const std::string problem = boxMarginProblem(a.box_margin); !problem.empty())
    throw BadArgs("--box-margin: " + problem);
  a.overlays = std::size_t(positive("overlays", 0, 0));
  a.overwrite = cl.has("overwrite");
  a.resume = cl.has("resume");
  if (!a.merge_dirs.empty()) {
    for (const std::string& f : given)
      if (f != "merge" && f != "overwrite" && f != "methods")
        throw BadArgs("--merge takes only OUT, the shard folders, --methods and --overwrite, not --" + f);
    // (--resume is among the refused: a merge is quick and starts again.)
    return a;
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
  std::set<std::string> seen, stems;
  for (const auto& m : a.methods) {
    if (!seen.insert(m).second)
      throw BadArgs("--methods: '" + m + "' given twice");
    const std::string stem = resultFileStem(m);
    if (!stems.insert(stem).second)
      throw BadArgs("--methods: '" + m + "' would write the same files as another method (" + stem + ".csv)");
    if (stem.size() > 200) // a file name, with "_scene..._inst....png", stays under 255 bytes
      throw BadArgs("--methods: '" + m + "' is too long for a file name (" + std::to_string(stem.size()) +
                    " > 200 characters; give the forests folder a shorter path)");
  }
  if (!a.time_reference.empty() && !seen.count(a.time_reference))
    throw BadArgs("--time-reference: '" + a.time_reference + "' is not one of --methods");
  if (a.time_reference.empty() && seen.count("ihf"))
    a.time_reference = "ihf";
  return a;
}

/** What chose the targets, in words: shards of one run must agree on it. */
std::string selectionOf(const Args& a)
{
  std::ostringstream os;
  os << "split " << a.split << ", frames " << a.frames << ", objects ";
  if (a.targets.objects.empty())
    os << "all";
  for (std::size_t i = 0; i < a.targets.objects.size(); ++i)
    os << (i ? "," : "") << a.targets.objects[i];
  os << ", depth " << (a.depth_range.empty() ? "any" : a.depth_range + " mm") << ", max targets "
     << a.targets.max_targets << ", seed " << a.targets.seed << ", models " << a.models << ", models_eval "
     << a.models_eval << ", forests " << (a.forests.empty() ? "-" : a.forests) << ", ihf options "
     << (a.ihf_options.empty() ? "-" : a.ihf_options) << ", box margin " << a.box_margin;
  if (a.localization) // (not said for registration: the selections of earlier runs stay the same)
    os << ", task localization (the whole image, no box)";
  return os.str();
}

/** The 1-minute load average (0 where /proc/loadavg cannot be read). */
double loadAverage()
{
  std::ifstream in("/proc/loadavg");
  double v = 0;
  in >> v;
  return in ? v : 0.0;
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

// A method's name as this tool spells it: a registered name, alone or with settings
// ("pcl-ppf+icp:rot=20").
bool isMethodSpelling(const std::string& s)
{
  std::vector<std::string> names = methodNames();
  for (const char* m : {"ihf-k0", "ihf", "ihf+icp", "ihf+refine", "detect"})
    names.push_back(m);
  for (const auto& m : names)
    if (s == m || s.rfind(m + ":", 0) == 0)
      return true;
  return false;
}

// The files this tool writes in --out, and overlays/<method>_scene*.png.
bool isOurResult(const fs::path& p, bool in_overlays)
{
  const std::string n = p.filename().string();
  if (in_overlays) {
    const std::size_t at = n.rfind("_scene");
    return p.extension() == ".png" && at != std::string::npos && isMethodSpelling(n.substr(0, at));
  }
  for (const char* ours : {"summary.json", "summary.md", "pr_curves.png", "command.txt", "records.jsonl", "run.json"})
    if (n == ours)
      return true;
  return p.extension() == ".csv" && isMethodSpelling(p.stem().string());
}

/** Where a run collects its results and its progress log until it has finished. */
fs::path stagingDir(const std::string& out) { return fs::path(progressLogPath(out)).parent_path(); }
fs::path progressPath(const std::string& out) { return progressLogPath(out); }

/** One hocp_bench at a time writes a folder: two (a resume started twice, two shards given
 *  one --out) would interleave their progress logs and results. Taken before anything in
 *  the folder is read. The lock is on the folder itself (flock), so nothing is left behind
 *  and a killed run frees it. A folder it created and that stays empty is removed again. */
class OutputLock {
public:
  explicit OutputLock(const fs::path& out) : out_(out)
  {
    created_ = !fs::exists(out_);
    if (!created_ && !fs::is_directory(out_))
      throw Error("--out: '" + out_.string() + "' exists and is not a folder");
    fs::create_directories(out_);
    fd_ = ::open(out_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd_ < 0)
      throw Error("cannot open the output folder '" + out_.string() + "' to lock it");
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd_);
      throw Error("another hocp_bench is writing to '" + out_.string() +
                  "' now; wait for it to end, or give another --out");
    }
  }
  ~OutputLock()
  {
    std::error_code ec;
    if (created_ && fs::is_empty(out_, ec))
      fs::remove(out_, ec);
    ::close(fd_);
  }
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

private:
  fs::path out_;
  bool created_ = false;
  int fd_ = -1;
};

/** The staging folder of a run inside --out (under an OutputLock); commit() moves the
 *  results to their real names. The destructor removes it, unless keepForResume() was
 *  called and nothing was committed: a run that stopped with finished targets keeps them. */
class Staging {
public:
  Staging(const std::string& out, bool resume) : out_(out), dir_(stagingDir(out))
  {
    if (!resume)
      fs::remove_all(dir_); // a stopped run that --overwrite discards
    fs::create_directories(dir_);
  }
  ~Staging()
  {
    if (kept_ && !committed_)
      return; // for --resume
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  Staging(const Staging&) = delete;
  Staging& operator=(const Staging&) = delete;
  const fs::path& dir() const { return dir_; }
  /** The progress log holds finished targets: a run that stops before its results are
   *  committed (a failure, a full disk at the end included) keeps them. */
  void keepForResume() { kept_ = true; }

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
    // summary.json last: a reader that sees it sees the whole set. The progress log stays
    // behind and goes with the folder.
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir_))
      if (e.is_regular_file() && e.path().filename() != "summary.json" && e.path() != progressPath(out_.string()))
        files.push_back(e.path());
    files.push_back(dir_ / "summary.json");
    for (const auto& f : files)
      fs::rename(f, out_ / f.filename());
    committed_ = true;
  }

private:
  fs::path out_, dir_;
  bool committed_ = false, kept_ = false;
};

void refuseToMix(const Args& args)
{
  const bool stopped = fs::exists(progressPath(args.out));
  if (args.resume && !stopped)
    throw Error("--resume: '" + args.out + "' holds no stopped run ('" + progressPath(args.out).string() +
                "' does not exist)");
  // (The OutputLock taken before has made the folder, or refused a file of that name.)
  if (stopped && !args.resume && !args.overwrite)
    throw Error("--out: '" + args.out + "' holds a stopped run" +
                (args.merge_dirs.empty() ? ": pass --resume to continue it, or --overwrite to start again"
                                         : ": pass --overwrite to replace it with the merge"));
  bool earlier_results = false;
  for (const auto& e : fs::directory_iterator(args.out))
    earlier_results |= e.path() != stagingDir(args.out);
  if (earlier_results && !args.overwrite)
    throw Error("--out: '" + args.out + "' is not empty (pass --overwrite to replace its results)");
}

/** The targets a stopped session of this run finished (--resume), checked against this
 *  shard's targets and the methods. */
Progress finishedTargets(const Args& args, const RunInfo& run_info, const std::vector<std::size_t>& mine)
{
  const std::string path = progressPath(args.out).string();
  Progress progress = readProgress(path, run_info);
  std::vector<bool> seen(mine.size(), false);
  for (const ProgressEntry& e : progress.entries) {
    const std::string where = "'" + path + "', the shard's target " + std::to_string(e.place);
    if (e.place >= mine.size())
      throw Error(where + ": the shard has " + std::to_string(mine.size()) + " targets");
    if (seen[e.place])
      throw Error(where + ": given twice (two runs wrote to this folder at once?)");
    seen[e.place] = true;
    if (e.records.size() != args.methods.size())
      throw Error(where + ": " + std::to_string(e.records.size()) + " records for " +
                  std::to_string(args.methods.size()) + " methods");
    for (std::size_t j = 0; j < e.records.size(); ++j)
      if (e.records[j].first != args.methods[j] || e.records[j].second.index != mine[e.place])
        throw Error(where + ": the record of " + e.records[j].first + " does not belong there");
  }
  return progress;
}

/** --merge OUT DIR...: the shards' records joined and every file written as one run would. */
int merge(const Args& args)
{
  const OutputLock lock(args.out);
  refuseToMix(args);
  for (const auto& d : args.merge_dirs) {
    if (!fs::is_directory(d))
      throw Error("--merge: shard folder '" + d + "' is not a folder");
    if (fs::equivalent(d, args.out)) // (the OutputLock has made OUT)
      throw Error("--merge: the output folder '" + args.out + "' is also a shard folder");
  }
  auto [info, runs] = mergeShards(args.merge_dirs, args.methods);
  info.command = args.command_line;
  Staging staging(args.out, false);
  writeResults(staging.dir().string(), info, runs);
  writeStringAtomically((staging.dir() / "command.txt").string(), args.command_line + "\n");
  staging.commit(args.overwrite);
  std::printf("hocp_bench: merged %zu shards (%zu targets, %zu methods) into %s\n", args.merge_dirs.size(),
              info.targets_total, runs.size(), args.out.c_str());
  return 0;
}

/** One target's record for one method: the estimate and its errors. */
TargetRecord measure(RegistrationMethod& method, const MethodInput& in, const Target& t, std::size_t index,
                     const ObjectData& od)
{
  TargetRecord rec;
  rec.index = index;
  rec.target = t;
  rec.diameter = od.model.diameter;
  rec.result = method.estimate(in);
  rec.error = rec.result.ok ? od.eval_points.error(t.gt_pose, rec.result.pose, od.model.symmetric)
                            : std::numeric_limits<double>::infinity();
  for (const auto& h : rec.result.hypotheses)
    rec.hyp_errors.push_back(od.eval_points.error(t.gt_pose, h.pose, od.model.symmetric));
  return rec;
}

void writeOverlay(const fs::path& dir, const std::string& name, std::size_t colour, const TargetRecord& rec,
                  bool second_instance, const DepthImage& depth, const Intrinsics& K, const ObjectData& od)
{
  const Target& t = rec.target;
  apps::Overlay o;
  o.box = t.box;
  o.ground_truth = t.gt_pose;
  char title[512];
  o.zoom = true; // the box and as much around it: a target is a few dozen pixels
  if (rec.result.ok) {
    o.poses.push_back({rec.result.pose, name, apps::overlayColour(colour), 2});
    o.shaded = {0}; // which way the pose faces
    std::snprintf(title, sizeof title, "%s scene %d im %d obj %d: err %.3f diam (%s), score %.3f, %.0f ms",
                  name.c_str(), t.scene_id, t.im_id, t.obj_id, rec.error / rec.diameter,
                  isCorrect(rec.error, rec.diameter, 0.10) ? "ok" : "wrong", rec.result.score,
                  rec.result.seconds * 1e3);
  }
  else
    std::snprintf(title, sizeof title, "%s scene %d im %d obj %d: failed (%s)", name.c_str(), t.scene_id, t.im_id,
                  t.obj_id, rec.result.error.c_str());
  o.title = title;
  // The instance index keeps a second instance of the object in the frame apart.
  const std::string file = resultFileStem(name) + "_scene" + std::to_string(t.scene_id) + "_im" +
                           std::to_string(t.im_id) + "_obj" + std::to_string(t.obj_id) +
                           (second_instance ? "_inst" + std::to_string(t.instance) : "") + ".png";
  apps::writeOverlayPng((dir / file).string(), depth, K, apps::objectSilhouette(od.model.mesh, K), o);
}

/** "ihf 0.012 ok 81 ms": one method's outcome on a target, for the progress line. */
std::string brief(const std::string& name, const TargetRecord& r)
{
  char buf[256];
  if (r.result.ok)
    std::snprintf(buf, sizeof buf, "%s %.3f %s %.0f ms", name.c_str(), r.error / r.diameter,
                  isCorrect(r.error, r.diameter, 0.10) ? "ok" : "wrong", r.result.seconds * 1e3);
  else
    std::snprintf(buf, sizeof buf, "%s failed (%s) %.0f ms", name.c_str(), r.result.error.c_str(),
                  r.result.seconds * 1e3);
  return buf;
}

int run(const Args& args)
{
  using Clock = StageClock;
  const auto t_start = Clock::now();
  const OutputLock lock(args.out);
  refuseToMix(args);

  // Methods first: an unknown name fails before any work.
  const auto forests = std::make_shared<eval::ForestSource>(args.forests); // each forest loaded once
  eval::registerIhfMethods(forests, args.ihf_options);
  eval::registerDetectMethod(forests);
  std::vector<std::unique_ptr<RegistrationMethod>> methods;
  for (const auto& n : args.methods) {
    methods.push_back(createMethod(n));
    if (args.localization && !methods.back()->findsWithoutBox())
      throw BadArgs("--methods: " + n +
                    " needs the target's box, which the localization task does not give (detect "
                    "is the forest without one)");
  }

  const std::string info_path = args.models + "/models_info.json";
  const auto info = bop::readModelsInfo(info_path);
  const auto scenes = bop::readSplit(args.dataset, args.split);
  if (scenes.empty())
    throw Error("no scenes under '" + args.dataset + "/" + args.split + "'");
  for (int obj : args.targets.objects)
    if (!info.count(obj))
      throw Error("--objects: object " + std::to_string(obj) + " is not in " + info_path);
  const std::vector<Target> all_targets = selectTargets(scenes, args.targets);
  if (all_targets.empty())
    throw Error("no targets: no instance with visib_fract >= " + std::to_string(args.targets.min_visib_fract) +
                " among the chosen objects, frames (" + args.frames + ")" +
                (args.depth_range.empty() ? "" : " and depths (" + args.depth_range + " mm)"));
  // Targets whose object already has a target in the frame (their overlays get the instance).
  std::vector<bool> second_instance(all_targets.size(), false);
  for (std::size_t i = 1; i < all_targets.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (std::tie(all_targets[j].scene_id, all_targets[j].im_id, all_targets[j].obj_id) ==
          std::tie(all_targets[i].scene_id, all_targets[i].im_id, all_targets[i].obj_id))
        second_instance[i] = true;
  for (std::size_t i = 0; i < all_targets.size(); ++i)
    if (args.localization && second_instance[i]) // (LM-O has one instance of each object per image)
      throw Error("--task localization: scene " + std::to_string(all_targets[i].scene_id) + " image " +
                  std::to_string(all_targets[i].im_id) + " holds more than one instance of object " +
                  std::to_string(all_targets[i].obj_id) + "; this task asks for one instance of each object per image");
  // This shard's targets, with their places in the whole list.
  std::vector<std::size_t> mine;
  for (std::size_t i = 0; i < all_targets.size(); ++i)
    if (int(i % std::size_t(args.shard_count)) == args.shard_index)
      mine.push_back(i);
  std::printf("hocp_bench: %zu scenes, %zu targets", scenes.size(), all_targets.size());
  if (args.shard_count > 1)
    std::printf(" (shard %d/%d: %zu of them)", args.shard_index, args.shard_count, mine.size());
  std::printf(", %zu methods, %d job(s)\n", methods.size(), args.jobs);

  // Every input is read and checked before any work and before anything is written:
  // depth images and model files first (cheap), then the meshes, then every method is
  // prepared (forests loaded, PPF models trained).
  std::map<int, const bop::Scene*> scene_by_id;
  for (const auto& s : scenes)
    scene_by_id[s.scene_id] = &s;
  for (std::size_t i : mine) {
    const Target& t = all_targets[i];
    if (!info.count(t.obj_id))
      throw Error("object " + std::to_string(t.obj_id) + " (" + scene_by_id.at(t.scene_id)->dir + "/scene_gt.json [" +
                  std::to_string(t.im_id) + "]) is not in " + info_path);
    for (const std::string& dir : {args.models, args.models_eval}) {
      const std::string path = bop::modelPath(dir, t.obj_id);
      if (!fs::exists(path))
        throw Error("object " + std::to_string(t.obj_id) + " (" + scene_by_id.at(t.scene_id)->dir + "/scene_gt.json [" +
                    std::to_string(t.im_id) + "]) has no model: '" + path + "' does not exist");
    }
  }
  std::map<std::pair<int, int>, DepthImage> depths;
  for (std::size_t i : mine) {
    const Target& t = all_targets[i];
    const auto key = std::make_pair(t.scene_id, t.im_id);
    if (!depths.count(key))
      depths[key] = bop::readFrameDepth(*scene_by_id.at(t.scene_id), t.im_id);
  }

  // Objects. Meshes are read as millimetres (BOP's unit); the models_info.json diameters
  // catch a model stored in another unit.
  std::map<int, ObjectData> objects;
  for (std::size_t i : mine) {
    const Target& t = all_targets[i];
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

  RunInfo run_info;
  run_info.dataset = args.dataset;
  run_info.command = args.command_line;
  run_info.selection = selectionOf(args);
  run_info.methods = args.methods;
  run_info.targets_total = all_targets.size();
  run_info.targets_hash = targetsHash(all_targets);
  run_info.shard_index = args.shard_index;
  run_info.shard_count = args.shard_count;
  run_info.jobs = args.jobs;
  run_info.pr_top_k = args.pr_top_k;
  run_info.time_reference = args.time_reference;
  run_info.cpus = int(std::thread::hardware_concurrency());
  run_info.load_start = loadAverage();

  // --resume: what the stopped sessions finished (checked before the long preparation).
  std::vector<ProgressEntry> finished;
  double earlier_elapsed = 0; // seconds of the stopped sessions, up to their last target
  int session = 1;
  std::uintmax_t whole_bytes = 0; // of the log: a line cut short is cut off before appending
  auto noteBuild = [&](const std::string& b) {
    if (std::find(run_info.builds.begin(), run_info.builds.end(), b) == run_info.builds.end())
      run_info.builds.push_back(b);
  };
  if (args.resume) {
    Progress progress = finishedTargets(args, run_info, mine);
    finished = std::move(progress.entries);
    whole_bytes = progress.whole_bytes;
    for (const ProgressSession& s : progress.sessions) {
      session = std::max(session, s.session + 1);
      noteBuild(s.build);
    }
    for (const ProgressEntry& e : finished) {
      earlier_elapsed = std::max(earlier_elapsed, e.elapsed);
      session = std::max(session, e.session + 1);
      noteBuild(e.build);
    }
    std::printf("hocp_bench: resuming %s: %zu of %zu targets finished by %d earlier session(s)\n", args.out.c_str(),
                finished.size(), mine.size(), session - 1);
    if (!run_info.builds.empty() && run_info.builds.back() != apps::buildId())
      std::printf("hocp_bench: note: the earlier sessions ran %s, this one runs %s (run.json lists both)\n",
                  run_info.builds.back().c_str(), apps::buildId());
  }
  noteBuild(apps::buildId());
  run_info.sessions = session;

  // Preparation, --jobs objects at a time (each object's methods in the given order, so
  // that a preparation two methods share is paid by the first).
  {
    std::vector<int> ids;
    for (const auto& [id, od] : objects)
      ids.push_back(id);
    std::atomic<std::size_t> next_object{0};
    std::mutex lock;
    std::exception_ptr failure;
    auto prepare = [&] {
      for (std::size_t k; (k = next_object++) < ids.size();)
        for (std::size_t mi = 0; mi < methods.size(); ++mi) {
          const std::string& name = args.methods[mi];
          const int id = ids[k];
          double seconds = 0;
          try {
            seconds = methods[mi]->prepare(objects.at(id).model);
          }
          catch (...) {
            std::string what = "unknown error";
            try {
              throw;
            }
            catch (const std::exception& e) {
              what = e.what();
            }
            catch (...) {
            }
            const std::lock_guard<std::mutex> guard(lock);
            if (!failure)
              failure =
                  std::make_exception_ptr(Error("method " + name + ", object " + std::to_string(id) + ": " + what));
            next_object = ids.size();
            return;
          }
          const std::lock_guard<std::mutex> guard(lock);
          run_info.prepare_seconds[name][id] = seconds;
          std::printf("[%s] object %d prepared in %.2f s\n", name.c_str(), id, seconds);
          std::fflush(stdout);
        }
    };
    std::vector<std::thread> pool;
    for (int j = 0; j < std::min<int>(args.jobs, int(ids.size())); ++j)
      pool.emplace_back(prepare);
    for (auto& th : pool)
      th.join();
    if (failure)
      std::rethrow_exception(failure);
  }

  // Results go to a staging folder inside --out and are moved to their real names only
  // when the run is complete: a failing run leaves the results of an earlier one intact.
  // Each finished target is appended to the progress log there, for --resume.
  Staging staging(args.out, args.resume);
  const fs::path stage = staging.dir();
  if (args.overlays > 0)
    fs::create_directories(stage / "overlays");
  std::vector<MethodRecords> runs;
  for (const auto& n : args.methods)
    runs.push_back({n, std::vector<TargetRecord>(mine.size())});
  std::vector<bool> is_finished(mine.size(), false);
  double load_sum = 0, load_max = run_info.load_start;
  for (ProgressEntry& e : finished) {
    is_finished[e.place] = true;
    load_sum += e.load;
    load_max = std::max(load_max, e.load);
    for (std::size_t j = 0; j < e.records.size(); ++j)
      runs[j].records[e.place] = std::move(e.records[j].second);
  }
  std::vector<std::size_t> todo; // places among this shard's targets
  for (std::size_t k = 0; k < mine.size(); ++k)
    if (!is_finished[k])
      todo.push_back(k);
  const std::string log_path = progressPath(args.out).string();
  const bool new_log = !fs::exists(log_path);
  if (!new_log)
    fs::resize_file(log_path, whole_bytes); // drops a line a kill cut short
  std::ofstream progress_log(log_path, std::ios::app);
  if (new_log)
    progress_log << progressHeader(run_info) << "\n";
  progress_log << progressSessionLine({session, apps::buildId(), args.jobs}) << "\n" << std::flush;
  if (!progress_log)
    throw Error("cannot write the progress log '" + log_path + "'");
  if (!finished.empty())
    staging.keepForResume();

  // Interleaved: every method on a target before the next target, starting with a
  // different method on each target, so that a change of the machine's load reaches every
  // method alike. Methods that cannot run beside themselves take `serial` (outside their
  // timing, which is estimate()'s own).
  std::atomic<std::size_t> next{0};
  std::mutex serial, progress;
  std::size_t done_now = 0; // by this session
  std::exception_ptr failure;
  const auto t_targets = Clock::now();
  auto worker = [&] {
    for (std::size_t n; (n = next++) < todo.size();) {
      try {
        const std::size_t k = todo[n];
        const std::size_t index = mine[k];
        const Target& t = all_targets[index];
        const ObjectData& od = objects.at(t.obj_id);
        const bop::Frame& f = scene_by_id.at(t.scene_id)->frames.at(t.im_id);
        const DepthImage& depth = depths.at({t.scene_id, t.im_id});
        MethodInput in;
        in.depth = &depth;
        in.K = f.K;
        in.box = args.localization ? Box{0, 0, f.K.width, f.K.height} : t.box;
        in.box_margin = args.box_margin;
        in.crop = depthToCloud(depth, f.K, in.box);
        in.model = &od.model;
        std::string line;
        for (std::size_t j = 0; j < methods.size(); ++j) {
          const std::size_t mi = (k + j) % methods.size(); // k: the place among this shard's targets
          TargetRecord rec;
          if (methods[mi]->concurrentEstimates())
            rec = measure(*methods[mi], in, t, index, od);
          else {
            std::lock_guard<std::mutex> lock(serial);
            rec = measure(*methods[mi], in, t, index, od);
          }
          line += (line.empty() ? "" : ", ") + brief(args.methods[mi], rec);
          if (index < args.overlays)
            writeOverlay(stage / "overlays", args.methods[mi], mi, rec, second_instance[index], depth, f.K, od);
          runs[mi].records[k] = std::move(rec);
        }
        ProgressEntry entry;
        entry.place = k;
        entry.load = loadAverage();
        entry.session = session;
        entry.build = apps::buildId();
        for (std::size_t mi = 0; mi < methods.size(); ++mi)
          entry.records.emplace_back(args.methods[mi], runs[mi].records[k]);
        std::lock_guard<std::mutex> lock(progress);
        entry.elapsed = earlier_elapsed + secondsSince(t_start);
        progress_log << progressLine(entry) << "\n" << std::flush;
        if (!progress_log)
          throw Error("cannot write the progress log '" + log_path + "'");
        staging.keepForResume();
        ++done_now;
        load_sum += entry.load;
        load_max = std::max(load_max, entry.load);
        const double elapsed = secondsSince(t_targets);
        const double eta = elapsed / double(done_now) * double(todo.size() - done_now);
        std::printf("[%zu/%zu] scene %d im %d obj %d: %s; ETA %s\n", finished.size() + done_now, mine.size(),
                    t.scene_id, t.im_id, t.obj_id, line.c_str(), hms(eta).c_str());
        std::fflush(stdout);
      }
      catch (...) {
        std::lock_guard<std::mutex> lock(progress);
        if (!failure)
          failure = std::current_exception();
        next = todo.size(); // the others stop after their current target
      }
    }
  };
  std::vector<std::thread> pool;
  for (int j = 0; j < args.jobs; ++j)
    pool.emplace_back(worker);
  for (auto& th : pool)
    th.join();
  const std::size_t done = finished.size() + done_now;
  if (failure) {
    if (done > 0)
      std::fprintf(stderr, "hocp_bench: the %zu finished targets are kept in %s: rerun with --resume to continue\n",
                   done, log_path.c_str());
    std::rethrow_exception(failure);
  }
  progress_log.close();

  run_info.load_mean = done ? load_sum / double(done) : run_info.load_start;
  run_info.load_max = load_max;
  run_info.wall_seconds = earlier_elapsed + secondsSince(t_start);
  for (const MethodSummary& s : writeResults(stage.string(), run_info, runs))
    std::printf("[%s] recall@0.10 %.3f, recall@0.08 %.3f, F1@0.08 %.3f, median %.0f ms, p90 %.0f ms, %d failed\n",
                s.name.c_str(), s.all.recall_010, s.all.recall_008, s.all.f1_008, s.all.ms_median, s.all.ms_p90,
                s.failures);
  writeStringAtomically((stage / "command.txt").string(), args.command_line + "\n"); // how to rerun it
  staging.commit(args.overwrite);
  if (args.overlays > 0)
    std::printf("hocp_bench: overlays of the first %zu targets per method in %s/overlays\n", args.overlays,
                args.out.c_str());
  std::printf("hocp_bench: wrote %s/{records.jsonl,run.json,summary.json,summary.md,pr_curves.png,command.txt,"
              "<method>.csv} in %s\n",
              args.out.c_str(), hms(secondsSince(t_start)).c_str());
  return 0;
}

} // namespace

int main(int argc, char** argv)
{
  Args args;
  const int parsed = cli::run("hocp_bench", [&] {
    const auto a = parseArgs(argc, argv);
    if (!a)
      return 0;
    args = *a;
    for (int i = 0; i < argc; ++i)
      args.command_line += (i ? " " : "") + std::string(argv[i]);
    return -1; // go on
  });
  if (parsed != -1)
    return parsed;
  try {
    return args.merge_dirs.empty() ? run(args) : merge(args);
  }
  catch (const std::exception& e) {
    std::cerr << "hocp_bench: error: " << e.what() << "\n";
    return 1;
  }
}
