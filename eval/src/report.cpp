#include <hocp/eval/report.h>
#include <hocp/render/atomic_file.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <iomanip>
#include <limits>
#include <sstream>

namespace hocp::eval {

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
    const std::size_t k = std::min<std::size_t>(std::size_t(std::max(pr_top_k, 1)),
                                                r.result.hypotheses.size());
    if (k == 0)
      hyps.push_back({int(i), r.result.score, isCorrect(r.error, r.diameter, 0.08)});
    for (std::size_t h = 0; h < k; ++h)
      hyps.push_back({int(i), r.result.hypotheses[h].score,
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

MethodSummary summarize(const std::string& name, const std::vector<TargetRecord>& records,
                        int pr_top_k)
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
  return m;
}

void writeBopCsv(const std::string& path, const std::vector<TargetRecord>& records)
{
  std::ostringstream os;
  os << "scene_id,im_id,obj_id,score,R,t,time\n";
  os << std::setprecision(9);
  for (const auto& r : records) {
    if (!r.result.ok)
      continue;
    const Eigen::Matrix3d R = r.result.pose.rotation();
    const Eigen::Vector3d t = r.result.pose.translation() * 1000.0;
    os << r.target.scene_id << ',' << r.target.im_id << ',' << r.target.obj_id << ','
       << r.result.score << ',';
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        os << R(i, j) << ((i == 2 && j == 2) ? ',' : ' ');
    os << t.x() << ' ' << t.y() << ' ' << t.z() << ',' << r.result.seconds << '\n';
  }
  writeStringAtomically(path, os.str());
}

namespace {

nlohmann::json num(double v)
{
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json statsJson(const Stats& s)
{
  return {{"targets", s.targets},        {"recall_0.10", num(s.recall_010)},
          {"recall_0.08", num(s.recall_008)}, {"f1_0.08", num(s.f1_008)},
          {"ms_median", num(s.ms_median)},   {"ms_p90", num(s.ms_p90)}};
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

void writeSummaryJson(const std::string& path, const std::string& dataset, int num_targets,
                      const std::vector<MethodSummary>& methods)
{
  nlohmann::json j;
  j["dataset"] = dataset;
  j["targets"] = num_targets;
  j["methods"] = nlohmann::json::object();
  for (const auto& m : methods) {
    nlohmann::json mj = statsJson(m.all);
    nlohmann::json bins = nlohmann::json::object();
    for (const auto& [bin, s] : m.by_visibility)
      bins[bin] = statsJson(s);
    mj["by_visibility"] = bins;
    j["methods"][m.name] = mj;
  }
  writeStringAtomically(path, j.dump(2) + "\n");
}

void writeSummaryMarkdown(const std::string& path, const std::string& dataset,
                          int num_targets, const std::vector<MethodSummary>& methods)
{
  std::ostringstream os;
  os << "# Benchmark summary\n\n";
  os << "Dataset: `" << dataset << "`, targets: " << num_targets
     << ". Correct = ADD (ADI for symmetric objects) <= z * diameter. F1 = maximum over "
        "the PR curve at z = 0.08. Times are wall clock per target.\n\n";
  os << "| method | targets | recall_0.10 | recall_0.08 | f1_0.08 | ms_median | ms_p90 |";
  for (const auto& bin : visibilityBinNames())
    os << " " << bin << " n | " << bin << " r_0.10 | " << bin << " r_0.08 | " << bin
       << " f1_0.08 |";
  os << "\n|---|---|---|---|---|---|---|";
  for (std::size_t i = 0; i < visibilityBinNames().size(); ++i)
    os << "---|---|---|---|";
  os << "\n";
  for (const auto& m : methods) {
    const Stats& s = m.all;
    os << "| " << m.name << " | " << s.targets << " | " << fmt(s.recall_010, 3) << " | "
       << fmt(s.recall_008, 3) << " | " << fmt(s.f1_008, 3) << " | " << fmt(s.ms_median, 1)
       << " | " << fmt(s.ms_p90, 1) << " |";
    for (const auto& bin : visibilityBinNames()) {
      const auto it = m.by_visibility.find(bin);
      const Stats b = it == m.by_visibility.end() ? Stats{} : it->second;
      os << " " << b.targets << " | " << fmt(b.recall_010, 3) << " | "
         << fmt(b.recall_008, 3) << " | " << fmt(b.f1_008, 3) << " |";
    }
    os << "\n";
  }
  os << "\n## Training and failures\n\n| method | failed targets | training s per object |\n"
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
    cv::putText(img, buf, px(v, 0) + cv::Point(-12, 22), font, 0.45, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    cv::putText(img, buf, px(0, v) + cv::Point(-38, 5), font, 0.45, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, px(0, 1), px(1, 0), cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "recall", cv::Point(left + pw / 2 - 25, H - 20), font, 0.6,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  {
    // Rotated y label: draw on a small image and rotate.
    cv::Mat lab(30, 120, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(lab, "precision", cv::Point(5, 22), font, 0.6, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    cv::Mat rot;
    cv::rotate(lab, rot, cv::ROTATE_90_COUNTERCLOCKWISE);
    rot.copyTo(img(cv::Rect(8, top + ph / 2 - 60, rot.cols, rot.rows)));
  }
  cv::putText(img, "PR curves, correct at 0.08 diameter (ADD / ADI)", cv::Point(left, 32),
              font, 0.6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  static const cv::Scalar colours[] = {
      {180, 119, 31}, {14, 127, 255}, {44, 160, 44},  {40, 39, 214},  {189, 103, 148},
      {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23}};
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
      cv::circle(img, px(m.all.pr.recall_at_max_f1, m.all.pr.precision_at_max_f1), 5, col, -1,
                 cv::LINE_AA);
    const cv::Point lp(left + pw + 20, top + 20 + 26 * li);
    cv::line(img, lp, lp + cv::Point(28, 0), col, 3, cv::LINE_AA);
    char buf[128];
    std::snprintf(buf, sizeof buf, "%s  F1 %.3f", m.name.c_str(), m.all.f1_008);
    cv::putText(img, buf, lp + cv::Point(36, 5), font, 0.45, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    ++li;
  }
  std::vector<uchar> buf;
  if (!cv::imencode(".png", img, buf))
    throw Error("cannot encode '" + path + "'");
  writeStringAtomically(path, std::string(buf.begin(), buf.end()));
}

} // namespace hocp::eval
