#include <hocp/eval/progress.h>
#include <hocp/eval/report.h>
#include <hocp/core/atomic_file.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <limits>
#include <set>
#include <tuple>
#include <sstream>

namespace hocp::eval {

namespace {

/** A score that is not a number ranks as 0, as it reads back from records.jsonl (null). */
double rankable(double score) { return std::isfinite(score) ? score : 0.0; }

/** "a, b, c". */
std::string commaList(const std::vector<std::string>& items)
{
  std::string out;
  for (const auto& x : items)
    out += (out.empty() ? "" : ", ") + x;
  return out;
}

} // namespace

Stats computeStats(const std::vector<TargetRecord>& records, int pr_top_k)
{
  Stats s;
  s.targets = int(records.size());
  std::vector<double> errors, diameters, ms;
  std::vector<ScoredHypothesis> hyps;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const auto& r = records[i];
    errors.push_back(r.result.ok ? r.error : std::numeric_limits<double>::infinity());
    diameters.push_back(r.diameter);
    ms.push_back(1000.0 * r.result.seconds);
    if (!r.result.ok)
      continue;
    const std::size_t k = std::min<std::size_t>(std::size_t(std::max(pr_top_k, 1)), r.result.hypotheses.size());
    if (k == 0)
      hyps.push_back({int(i), rankable(r.result.score), isCorrect(r.error, r.diameter, 0.08)});
    for (std::size_t h = 0; h < k; ++h)
      hyps.push_back({int(i), rankable(r.result.hypotheses[h].score),
                      h < r.hyp_errors.size() && isCorrect(r.hyp_errors[h], r.diameter, 0.08)});
  }
  s.recall_010 = recall(errors, diameters, 0.10);
  s.recall_008 = recall(errors, diameters, 0.08);
  s.pr = prCurve(hyps, s.targets);
  s.f1_008 = s.pr.max_f1;
  s.ms_median = percentile(ms, 50);
  s.ms_p90 = percentile(ms, 90);
  return s;
}

MethodSummary summarize(const std::string& name, const std::vector<TargetRecord>& records, int pr_top_k,
                        const std::vector<TargetRecord>* reference)
{
  MethodSummary m;
  m.name = name;
  m.all = computeStats(records, pr_top_k);
  for (const auto& bin : visibilityBinNames()) {
    std::vector<TargetRecord> sub;
    for (const auto& r : records)
      if (visibilityBin(r.target.visib_fract) == bin)
        sub.push_back(r);
    m.by_visibility[bin] = computeStats(sub, pr_top_k);
  }
  for (const auto& r : records)
    m.failures += r.result.ok ? 0 : 1;
  if (reference) {
    std::map<std::size_t, double> ref_seconds;
    for (const auto& r : *reference)
      ref_seconds[r.index] = r.result.seconds;
    std::vector<double> ratios;
    for (const auto& r : records) {
      const auto it = ref_seconds.find(r.index);
      if (it != ref_seconds.end() && it->second > 0)
        ratios.push_back(r.result.seconds / it->second);
    }
    m.time_ratio_median = median(ratios);
  }
  return m;
}

void writeBopCsv(const std::string& path, const std::vector<TargetRecord>& records)
{
  std::vector<bop::Estimate> estimates;
  for (const auto& r : records)
    if (r.result.ok)
      estimates.push_back(
          {r.target.scene_id, r.target.im_id, r.target.obj_id, r.result.score, r.result.pose, r.result.seconds});
  bop::writeResultsCsv(path, estimates);
}

namespace {

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json statsJson(const Stats& s)
{
  return {{"targets", s.targets},     {"recall_0.10", num(s.recall_010)}, {"recall_0.08", num(s.recall_008)},
          {"f1_0.08", num(s.f1_008)}, {"ms_median", num(s.ms_median)},    {"ms_p90", num(s.ms_p90)}};
}

nlohmann::json poseJson(const Pose& p)
{
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      a.push_back(p.matrix()(r, c));
  return a;
}

Pose poseFrom(const nlohmann::json& a)
{
  if (!a.is_array() || a.size() != 16)
    throw Error("a pose is not 16 numbers");
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const nlohmann::json& v = a.at(std::size_t(4 * r + c));
      M(r, c) = v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>(); // null: not finite
    }
  return Pose(M);
}

nlohmann::json boxJson(const Box& b) { return {b.x, b.y, b.width, b.height}; }

Box boxFrom(const nlohmann::json& a)
{
  if (!a.is_array() || a.size() != 4)
    throw Error("a box is not 4 numbers");
  Box b;
  b.x = a[0].get<int>();
  b.y = a[1].get<int>();
  b.width = a[2].get<int>();
  b.height = a[3].get<int>();
  return b;
}

/** +inf and NaN as null; null back as +inf (an error that does not exist). */
double numberOrInf(const nlohmann::json& v)
{
  return v.is_null() ? std::numeric_limits<double>::infinity() : v.get<double>();
}

/** A score written as null (not a number) reads back as NaN, so that it is written again
 *  as null and ranks as 0 (rankable()) either way. */
double scoreFrom(const nlohmann::json& v)
{
  return v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>();
}

nlohmann::json runInfoJson(const RunInfo& info)
{
  nlohmann::json prep = nlohmann::json::object();
  for (const auto& [m, per_obj] : info.prepare_seconds) {
    nlohmann::json o = nlohmann::json::object();
    for (const auto& [obj, sec] : per_obj)
      o[std::to_string(obj)] = sec;
    prep[m] = o;
  }
  return {{"dataset", info.dataset},
          {"command", info.command},
          {"selection", info.selection},
          {"methods", info.methods},
          {"targets_total", info.targets_total},
          {"targets_hash", info.targets_hash},
          {"shard", {info.shard_index, info.shard_count}},
          {"jobs", info.jobs},
          {"pr_top_k", info.pr_top_k},
          {"time_reference", info.time_reference},
          {"prepare_seconds", prep},
          {"wall_seconds", info.wall_seconds},
          {"cpus", info.cpus},
          {"load", {{"start", info.load_start}, {"mean", info.load_mean}, {"max", info.load_max}}},
          {"merged_from", info.merged_from},
          {"builds", info.builds},
          {"sessions", info.sessions}};
}

std::string fmt(double v, int prec)
{
  if (!std::isfinite(v))
    return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}

} // namespace

void writeSummaryJson(const std::string& path, const RunInfo& info, int num_targets,
                      const std::vector<MethodSummary>& methods)
{
  nlohmann::json j;
  j["dataset"] = info.dataset;
  j["targets"] = num_targets;
  j["methods"] = nlohmann::json::object();
  for (const auto& m : methods) {
    nlohmann::json mj = statsJson(m.all);
    nlohmann::json bins = nlohmann::json::object();
    for (const auto& [bin, s] : m.by_visibility)
      bins[bin] = statsJson(s);
    mj["by_visibility"] = bins;
    mj["failures"] = m.failures;
    mj["time_ratio_median"] = num(m.time_ratio_median);
    nlohmann::json prep = nlohmann::json::object();
    for (const auto& [obj, sec] : m.train_seconds)
      prep[std::to_string(obj)] = sec;
    mj["prepare_seconds"] = prep;
    j["methods"][m.name] = mj;
  }
  j["run"] = runInfoJson(info);
  writeStringAtomically(path, j.dump(2) + "\n");
}

void writeSummaryMarkdown(const std::string& path, const RunInfo& info, int num_targets,
                          const std::vector<MethodSummary>& methods)
{
  std::ostringstream os;
  os << "# Benchmark summary\n\n";
  os << "Dataset: `" << info.dataset << "`, targets: " << num_targets << " (" << info.selection
     << "). Correct = ADD (ADI for symmetric objects) <= z * diameter. F1 = maximum over "
        "the PR curve at z = 0.08. Times are wall clock per target; the methods ran "
        "interleaved, each target by every method in turn";
  if (!info.time_reference.empty())
    os << "; time ratio = median over targets of the method's time / " << info.time_reference << "'s";
  os << ".\n\nRun: " << info.jobs << " job(s) on " << info.cpus << " CPUs, 1-minute load " << fmt(info.load_start, 1)
     << " at the start, " << fmt(info.load_mean, 1) << " mean, " << fmt(info.load_max, 1) << " max; "
     << fmt(info.wall_seconds / 60, 1) << " min";
  if (!info.merged_from.empty())
    os << " (summed over " << info.merged_from.size() << " merged shards)";
  if (info.sessions > 1)
    os << "; the targets were estimated in " << info.sessions << " sessions (--resume, shards)";
  if (!info.builds.empty()) {
    os << "; build" << (info.builds.size() > 1 ? "s " : " ");
    for (std::size_t i = 0; i < info.builds.size(); ++i)
      os << (i ? ", " : "") << "`" << info.builds[i] << "`";
  }
  os << ".\n\n";
  os << "| method | targets | recall_0.10 | recall_0.08 | f1_0.08 | ms_median | ms_p90 | time ratio |";
  for (const auto& bin : visibilityBinNames())
    os << " " << bin << " n | " << bin << " r_0.10 | " << bin << " r_0.08 | " << bin << " f1_0.08 |";
  os << "\n|---|---|---|---|---|---|---|---|";
  for (std::size_t i = 0; i < visibilityBinNames().size(); ++i)
    os << "---|---|---|---|";
  os << "\n";
  for (const auto& m : methods) {
    const Stats& s = m.all;
    os << "| " << m.name << " | " << s.targets << " | " << fmt(s.recall_010, 3) << " | " << fmt(s.recall_008, 3)
       << " | " << fmt(s.f1_008, 3) << " | " << fmt(s.ms_median, 1) << " | " << fmt(s.ms_p90, 1) << " | "
       << fmt(m.time_ratio_median, 2) << " |";
    for (const auto& bin : visibilityBinNames()) {
      const auto it = m.by_visibility.find(bin);
      const Stats b = it == m.by_visibility.end() ? Stats{} : it->second;
      os << " " << b.targets << " | " << fmt(b.recall_010, 3) << " | " << fmt(b.recall_008, 3) << " | "
         << fmt(b.f1_008, 3) << " |";
    }
    os << "\n";
  }
  os << "\n## Preparation and failures\n\nPreparation (training, loading a forest) is not part of "
        "the per-target times. Methods that share one (pcl-ppf and pcl-ppf+icp) show it at "
        "the first.\n\n| method | failed targets | preparation s per object |\n"
        "|---|---|---|\n";
  for (const auto& m : methods) {
    os << "| " << m.name << " | " << m.failures << " | ";
    bool first = true;
    for (const auto& [obj, sec] : m.train_seconds) {
      os << (first ? "" : ", ") << obj << ": " << fmt(sec, 2);
      first = false;
    }
    os << " |\n";
  }
  writeStringAtomically(path, os.str());
}

void writePrCurvesPng(const std::string& path, const std::vector<MethodSummary>& methods)
{
  const int W = 900, H = 700, left = 80, right = 260, top = 50, bottom = 70;
  const int pw = W - left - right, ph = H - top - bottom;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  auto px = [&](double r, double p) {
    return cv::Point(left + int(std::lround(r * pw)), top + int(std::lround((1 - p) * ph)));
  };
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  // Grid and ticks.
  for (int i = 0; i <= 10; ++i) {
    const double v = i / 10.0;
    cv::line(img, px(v, 0), px(v, 1), cv::Scalar(225, 225, 225), 1);
    cv::line(img, px(0, v), px(1, v), cv::Scalar(225, 225, 225), 1);
    char buf[16];
    std::snprintf(buf, sizeof buf, "%.1f", v);
    cv::putText(img, buf, px(v, 0) + cv::Point(-12, 22), font, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img, buf, px(0, v) + cv::Point(-38, 5), font, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  cv::rectangle(img, px(0, 1), px(1, 0), cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "recall", cv::Point(left + pw / 2 - 25, H - 20), font, 0.6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  {
    // Rotated y label: draw on a small image and rotate.
    cv::Mat lab(30, 120, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(lab, "precision", cv::Point(5, 22), font, 0.6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::Mat rot;
    cv::rotate(lab, rot, cv::ROTATE_90_COUNTERCLOCKWISE);
    rot.copyTo(img(cv::Rect(8, top + ph / 2 - 60, rot.cols, rot.rows)));
  }
  cv::putText(img, "PR curves, correct at 0.08 diameter (ADD / ADI)", cv::Point(left, 32), font, 0.6,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  static const cv::Scalar colours[] = {{180, 119, 31},  {14, 127, 255}, {44, 160, 44},   {40, 39, 214},
                                       {189, 103, 148}, {75, 86, 140},  {194, 119, 227}, {127, 127, 127},
                                       {34, 189, 188},  {207, 190, 23}};
  int li = 0;
  for (const auto& m : methods) {
    const cv::Scalar col = colours[li % 10];
    std::vector<cv::Point> pts;
    double prev_r = 0;
    for (const auto& p : m.all.pr.points) {
      if (pts.empty())
        pts.push_back(px(0, p.precision));
      pts.push_back(px(prev_r, p.precision));
      pts.push_back(px(p.recall, p.precision));
      prev_r = p.recall;
    }
    if (pts.size() >= 2)
      cv::polylines(img, pts, false, col, 2, cv::LINE_AA);
    if (m.all.pr.max_f1 > 0)
      cv::circle(img, px(m.all.pr.recall_at_max_f1, m.all.pr.precision_at_max_f1), 5, col, -1, cv::LINE_AA);
    const cv::Point lp(left + pw + 20, top + 20 + 26 * li);
    cv::line(img, lp, lp + cv::Point(28, 0), col, 3, cv::LINE_AA);
    char buf[128];
    std::snprintf(buf, sizeof buf, "%s  F1 %.3f", m.name.c_str(), m.all.f1_008);
    cv::putText(img, buf, lp + cv::Point(36, 5), font, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    ++li;
  }
  std::vector<uchar> buf;
  if (!cv::imencode(".png", img, buf))
    throw Error("cannot encode '" + path + "'");
  writeStringAtomically(path, std::string(buf.begin(), buf.end()));
}

std::string recordJson(const std::string& method, const TargetRecord& r)
{
  const Target& t = r.target;
  nlohmann::json hyps = nlohmann::json::array();
  for (std::size_t h = 0; h < r.result.hypotheses.size(); ++h)
    hyps.push_back({{"pose", poseJson(r.result.hypotheses[h].pose)},
                    {"score", num(r.result.hypotheses[h].score)},
                    {"error_m", h < r.hyp_errors.size() ? num(r.hyp_errors[h]) : nlohmann::json(nullptr)}});
  // Ordered keys (nlohmann::ordered_json would be as good): the target first, then the result.
  nlohmann::ordered_json j;
  j["method"] = method;
  j["index"] = r.index;
  j["scene_id"] = t.scene_id;
  j["im_id"] = t.im_id;
  j["obj_id"] = t.obj_id;
  j["instance"] = t.instance;
  j["visib_fract"] = t.visib_fract;
  j["diameter"] = r.diameter;
  j["gt_pose"] = poseJson(t.gt_pose);
  j["bbox_obj"] = boxJson(t.bbox_obj);
  j["box"] = boxJson(t.box);
  j["ok"] = r.result.ok;
  j["fault"] = r.result.error;
  j["pose"] = poseJson(r.result.pose);
  j["score"] = num(r.result.score);
  j["error_m"] = r.result.ok ? num(r.error) : nlohmann::json(nullptr);
  j["error_diam"] = r.result.ok && r.diameter > 0 ? num(r.error / r.diameter) : nlohmann::json(nullptr);
  j["seconds"] = r.result.seconds;
  if (!r.result.stages.empty()) { // [[name, seconds], ...]: pairs keep the pipeline order
    nlohmann::json stages = nlohmann::json::array();
    for (const auto& st : r.result.stages)
      stages.push_back({st.name, st.seconds});
    j["stages"] = stages;
  }
  j["hypotheses"] = hyps;
  return j.dump();
}

std::pair<std::string, TargetRecord> parseRecordJson(const std::string& line)
{
  const nlohmann::json j = nlohmann::json::parse(line);
  TargetRecord r;
  r.index = j.at("index").get<std::size_t>();
  Target& t = r.target;
  t.scene_id = j.at("scene_id").get<int>();
  t.im_id = j.at("im_id").get<int>();
  t.obj_id = j.at("obj_id").get<int>();
  t.instance = j.at("instance").get<int>();
  t.visib_fract = j.at("visib_fract").get<double>();
  t.gt_pose = poseFrom(j.at("gt_pose"));
  t.bbox_obj = boxFrom(j.at("bbox_obj"));
  t.box = boxFrom(j.at("box"));
  r.diameter = j.at("diameter").get<double>();
  r.result.ok = j.at("ok").get<bool>();
  r.result.error = j.at("fault").get<std::string>();
  r.result.pose = poseFrom(j.at("pose"));
  r.result.score = scoreFrom(j.at("score"));
  r.result.seconds = j.at("seconds").get<double>();
  if (j.contains("stages"))
    for (const auto& st : j.at("stages"))
      r.result.stages.push_back({st.at(0).get<std::string>(), st.at(1).get<double>()});
  r.error = numberOrInf(j.at("error_m"));
  for (const auto& h : j.at("hypotheses")) {
    r.result.hypotheses.push_back({poseFrom(h.at("pose")), scoreFrom(h.at("score"))});
    r.hyp_errors.push_back(numberOrInf(h.at("error_m")));
  }
  return {j.at("method").get<std::string>(), std::move(r)};
}

std::vector<MethodRecords> readRecords(const std::string& path)
{
  std::ifstream in(path);
  if (!in)
    throw Error("cannot read '" + path + "'");
  std::vector<MethodRecords> out;
  std::map<std::string, std::size_t> slot;
  std::string line;
  for (int no = 1; std::getline(in, line); ++no) {
    if (line.empty())
      continue;
    try {
      auto [method, r] = parseRecordJson(line);
      auto it = slot.find(method);
      if (it == slot.end()) {
        it = slot.emplace(method, out.size()).first;
        out.push_back({method, {}});
      }
      out[it->second].records.push_back(std::move(r));
    }
    catch (const std::exception& e) {
      throw Error("'" + path + "' line " + std::to_string(no) + ": not a benchmark record (" + e.what() + ")");
    }
  }
  return out;
}

RunInfo readRunInfo(const std::string& path)
{
  std::ifstream in(path);
  if (!in)
    throw Error("cannot read '" + path + "'");
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    RunInfo info;
    info.dataset = j.at("dataset").get<std::string>();
    info.command = j.at("command").get<std::string>();
    info.selection = j.at("selection").get<std::string>();
    info.methods = j.at("methods").get<std::vector<std::string>>();
    info.targets_total = j.at("targets_total").get<std::size_t>();
    info.targets_hash = j.at("targets_hash").get<std::string>();
    info.shard_index = j.at("shard").at(0).get<int>();
    info.shard_count = j.at("shard").at(1).get<int>();
    info.jobs = j.at("jobs").get<int>();
    info.pr_top_k = j.at("pr_top_k").get<int>();
    info.time_reference = j.at("time_reference").get<std::string>();
    for (const auto& [m, per_obj] : j.at("prepare_seconds").items())
      for (const auto& [obj, sec] : per_obj.items())
        info.prepare_seconds[m][std::stoi(obj)] = sec.get<double>();
    info.wall_seconds = j.at("wall_seconds").get<double>();
    info.cpus = j.at("cpus").get<int>();
    info.load_start = j.at("load").at("start").get<double>();
    info.load_mean = j.at("load").at("mean").get<double>();
    info.load_max = j.at("load").at("max").get<double>();
    info.merged_from = j.at("merged_from").get<std::vector<std::string>>();
    // Newer keys: absent from the run.json of earlier builds.
    info.builds = j.value("builds", std::vector<std::string>{});
    info.sessions = j.value("sessions", 1);
    return info;
  }
  catch (const std::exception& e) {
    throw Error("'" + path + "': not a hocp_bench run.json (" + e.what() + ")");
  }
}

std::string targetsHash(const std::vector<Target>& targets)
{
  std::uint64_t h = 0x9e3779b97f4a7c15ull;
  auto mix = [&](std::uint64_t v) { h = splitmix64(h ^ v); };
  for (const auto& t : targets) {
    for (int v : {t.scene_id, t.im_id, t.obj_id, t.instance, t.box.x, t.box.y, t.box.width, t.box.height})
      mix(std::uint64_t(std::int64_t(v)));
    for (int i = 0; i < 16; ++i) {
      const double x = t.gt_pose.matrix()(i / 4, i % 4);
      std::uint64_t bits = 0;
      std::memcpy(&bits, &x, sizeof bits);
      mix(bits);
    }
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string resultFileStem(const std::string& method)
{
  std::string stem = method;
  std::replace(stem.begin(), stem.end(), '/', '_');
  return stem;
}

std::vector<MethodSummary> writeResults(const std::string& dir, const RunInfo& info,
                                        const std::vector<MethodRecords>& runs)
{
  const std::vector<TargetRecord>* reference = nullptr;
  for (const auto& run : runs)
    if (run.name == info.time_reference)
      reference = &run.records;
  std::vector<MethodSummary> summaries;
  std::string lines;
  int num_targets = 0;
  for (const auto& run : runs) {
    writeBopCsv(dir + "/" + resultFileStem(run.name) + ".csv", run.records);
    MethodSummary s = summarize(run.name, run.records, info.pr_top_k, reference);
    const auto prep = info.prepare_seconds.find(run.name);
    if (prep != info.prepare_seconds.end())
      s.train_seconds = prep->second;
    summaries.push_back(std::move(s));
    num_targets = std::max(num_targets, int(run.records.size()));
    for (const auto& r : run.records)
      lines += recordJson(run.name, r) + "\n";
  }
  writeStringAtomically(dir + "/records.jsonl", lines);
  writeStringAtomically(dir + "/run.json", runInfoJson(info).dump(2) + "\n");
  writeSummaryMarkdown(dir + "/summary.md", info, num_targets, summaries);
  writePrCurvesPng(dir + "/pr_curves.png", summaries);
  writeSummaryJson(dir + "/summary.json", info, num_targets, summaries); // last: it says the set is whole
  return summaries;
}

std::pair<RunInfo, std::vector<MethodRecords>> mergeShards(const std::vector<std::string>& dirs,
                                                           const std::vector<std::string>& methods)
{
  if (dirs.empty())
    throw Error("merge: no shard folders given");
  for (std::size_t i = 0; i < methods.size(); ++i)
    if (std::find(methods.begin(), methods.begin() + i, methods[i]) != methods.begin() + i)
      throw Error("merge: method '" + methods[i] + "' is asked for twice");
  RunInfo merged;
  std::vector<MethodRecords> runs;
  std::set<int> seen_shards;
  std::map<std::string, std::map<int, int>> prepared_by; // shards that prepared each object
  double load_sum = 0;
  for (std::size_t k = 0; k < dirs.size(); ++k) {
    const std::string& dir = dirs[k];
    if (std::filesystem::exists(progressLogPath(dir)))
      throw Error("merge: '" + dir +
                  "' holds a stopped run (.hocp_bench.partial/progress.jsonl): finish it with "
                  "--resume, or remove it, before merging");
    RunInfo info = readRunInfo(dir + "/run.json");
    auto records = readRecords(dir + "/records.jsonl");
    if (!methods.empty()) {
      // Only the asked-for methods, in the asked-for order: shards that ran more methods
      // (an extra baseline on some of them) still join on what they share.
      auto kept = [&](const std::string& name) {
        return std::find(methods.begin(), methods.end(), name) != methods.end();
      };
      for (const auto& m : methods)
        if (std::find(info.methods.begin(), info.methods.end(), m) == info.methods.end())
          throw Error("merge: '" + dir + "' did not run method '" + m + "' (it ran " + commaList(info.methods) + ")");
      if (!info.time_reference.empty() && !kept(info.time_reference))
        throw Error("merge: the time reference '" + info.time_reference + "' of '" + dir +
                    "' is not among the methods kept; keep it, the time ratios need it");
      info.methods = methods;
      for (auto it = info.prepare_seconds.begin(); it != info.prepare_seconds.end();)
        it = kept(it->first) ? std::next(it) : info.prepare_seconds.erase(it);
      records.erase(
          std::remove_if(records.begin(), records.end(), [&](const MethodRecords& r) { return !kept(r.name); }),
          records.end());
    }
    if (k == 0) {
      merged = info;
      merged.wall_seconds = 0;
      merged.load_max = 0;
      merged.prepare_seconds.clear();
      merged.merged_from.clear();
      merged.builds.clear();
      merged.sessions = 0;
      for (const auto& m : info.methods)
        runs.push_back({m, {}});
    }
    else {
      auto differs = [&](const std::string& what) {
        return Error("merge: '" + dir + "' is not a shard of the same run as '" + dirs[0] + "' (" + what + " differ)");
      };
      if (info.dataset != merged.dataset)
        throw differs("datasets");
      if (info.methods != merged.methods)
        throw differs("methods");
      if (info.selection != merged.selection || info.targets_total != merged.targets_total ||
          info.targets_hash != merged.targets_hash)
        throw differs("target selections");
      if (info.shard_count != merged.shard_count)
        throw differs("shard counts");
      if (info.pr_top_k != merged.pr_top_k || info.time_reference != merged.time_reference)
        throw differs("--pr-top-k or --time-reference");
    }
    if (!seen_shards.insert(info.shard_index).second)
      throw Error("merge: shard " + std::to_string(info.shard_index) + "/" + std::to_string(info.shard_count) +
                  " is given twice ('" + dir + "')");
    merged.wall_seconds += info.wall_seconds;
    merged.load_max = std::max(merged.load_max, info.load_max);
    load_sum += info.load_mean;
    merged.merged_from.push_back(dir);
    merged.sessions += info.sessions;
    std::vector<std::string> builds = info.builds;
    if (builds.empty()) // a run.json from before builds were recorded
      builds.push_back("unknown (a build older than run.json's builds)");
    for (const auto& b : builds)
      if (std::find(merged.builds.begin(), merged.builds.end(), b) == merged.builds.end())
        merged.builds.push_back(b);
    // Preparation is paid by every shard that has the object: the merged figure is the
    // mean over those shards.
    for (const auto& [m, per_obj] : info.prepare_seconds)
      for (const auto& [obj, sec] : per_obj) {
        merged.prepare_seconds[m][obj] += sec;
        ++prepared_by[m][obj];
      }
    for (auto& mr : records) {
      auto it = std::find_if(runs.begin(), runs.end(), [&](const MethodRecords& x) { return x.name == mr.name; });
      if (it == runs.end())
        throw Error("merge: '" + dir + "/records.jsonl' has records of method '" + mr.name +
                    "', which its run.json does not list");
      for (auto& r : mr.records) {
        if (r.index >= merged.targets_total || int(r.index % std::size_t(merged.shard_count)) != info.shard_index)
          throw Error("merge: '" + dir + "/records.jsonl' has target " + std::to_string(r.index) +
                      ", which is not in shard " + std::to_string(info.shard_index) + "/" +
                      std::to_string(merged.shard_count));
        it->records.push_back(std::move(r));
      }
    }
  }
  if (int(seen_shards.size()) != merged.shard_count)
    throw Error("merge: " + std::to_string(seen_shards.size()) + " of " + std::to_string(merged.shard_count) +
                " shards given; every shard is needed");
  for (auto& run : runs) {
    std::sort(run.records.begin(), run.records.end(),
              [](const TargetRecord& a, const TargetRecord& b) { return a.index < b.index; });
    for (std::size_t i = 0; i < run.records.size(); ++i)
      if (run.records[i].index != i)
        throw Error("merge: method '" + run.name + "' has " +
                    (i > 0 && run.records[i].index == run.records[i - 1].index
                         ? "target " + std::to_string(i - 1) + " twice"
                         : "no record of target " + std::to_string(i)));
    if (run.records.size() != merged.targets_total)
      throw Error("merge: method '" + run.name + "' has " + std::to_string(run.records.size()) + " of " +
                  std::to_string(merged.targets_total) + " targets");
  }
  for (auto& [m, per_obj] : merged.prepare_seconds)
    for (auto& [obj, sec] : per_obj)
      sec /= double(prepared_by[m][obj]);
  // Every method's record i is the same target.
  for (std::size_t i = 0; i < merged.targets_total; ++i)
    for (const auto& run : runs) {
      const Target &a = runs.front().records[i].target, &b = run.records[i].target;
      if (std::tie(a.scene_id, a.im_id, a.instance) != std::tie(b.scene_id, b.im_id, b.instance))
        throw Error("merge: target " + std::to_string(i) + " is scene " + std::to_string(a.scene_id) + " image " +
                    std::to_string(a.im_id) + " for " + runs.front().name + " but image " + std::to_string(b.im_id) +
                    " for " + run.name);
    }
  merged.shard_index = 0;
  merged.shard_count = 1;
  merged.load_mean = load_sum / double(dirs.size());
  return {merged, runs};
}

} // namespace hocp::eval
