#include <hocp/detection/calibration.h>
#include <hocp/core/atomic_file.h>
#include <hocp/core/camera.h> // hocp::Error
#include <hocp/core/json_range.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace hocp {

namespace {
double logistic(double x) { return x >= 0 ? 1.0 / (1.0 + std::exp(-x)) : std::exp(x) / (1.0 + std::exp(x)); }
} // namespace

double ScoreCalibration::probability(double score) const
{
  if (!std::isfinite(score))
    return 0;
  if (!fitted)
    return std::clamp(score, 0.0, 1.0);
  return logistic(slope * score + offset);
}

void ScoreCalibration::save(const std::string& path) const
{
  if (!fitted)
    throw Error("score calibration " + path + ": not fitted (fitScoreCalibration() first)");
  nlohmann::json j{{"format", "hocp-score-calibration"},
                   {"version", 1},
                   {"slope", slope},
                   {"offset", offset},
                   {"samples", samples},
                   {"source", source}};
  writeStringAtomically(path, j.dump(2) + "\n");
}

ScoreCalibration ScoreCalibration::load(const std::string& path)
{
  std::ifstream in(path);
  if (!in)
    throw Error("score calibration " + path + ": cannot be read (missing or not a file)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  }
  catch (const std::exception& e) {
    throw Error("score calibration " + path + ": not JSON (" + e.what() + ")");
  }
  if (!j.is_object() || j.value("format", "") != "hocp-score-calibration")
    throw Error("score calibration " + path + ": not a score calibration (no \"format\": \"hocp-score-calibration\")");
  ScoreCalibration c;
  for (const char* key : {"slope", "offset"}) {
    if (!j.contains(key) || !j[key].is_number() || !std::isfinite(j[key].get<double>()))
      throw Error("score calibration " + path + ": \"" + key + "\" is missing or not a finite number");
  }
  c.slope = j["slope"].get<double>();
  c.offset = j["offset"].get<double>();
  if (j.contains("samples")) {
    if (!j["samples"].is_number_integer() || !jsonIntegerFits<int>(j["samples"]) || j["samples"].get<int>() < 0)
      throw Error("score calibration " + path + ": \"samples\" is not a count");
    c.samples = j["samples"].get<int>();
  }
  if (j.contains("source") && j["source"].is_string())
    c.source = j["source"].get<std::string>();
  c.fitted = true;
  return c;
}

ScoreCalibration fitScoreCalibration(const std::vector<double>& scores, const std::vector<bool>& correct)
{
  if (scores.size() != correct.size())
    throw Error("score calibration: " + std::to_string(scores.size()) + " scores but " +
                std::to_string(correct.size()) + " labels");
  if (scores.size() < 10)
    throw Error("score calibration: " + std::to_string(scores.size()) + " labelled scores, at least 10 are needed");
  int positives = 0;
  for (std::size_t i = 0; i < scores.size(); ++i) {
    if (!std::isfinite(scores[i]))
      throw Error("score calibration: score " + std::to_string(i) + " is not finite");
    positives += correct[i] ? 1 : 0;
  }
  if (positives == 0 || positives == int(scores.size()))
    throw Error(std::string("score calibration: every pose is ") + (positives == 0 ? "wrong" : "right") +
                ", so the scores cannot be mapped to a probability");
  // Newton's method on the log-likelihood in (slope, offset), a ridge of 1e-3 on the slope
  // (separable scores would otherwise drive it to infinity). Starts at the base rate.
  const double n = double(scores.size()), ridge = 1e-3;
  double a = 0, b = std::log(positives / (n - positives));
  for (int it = 0; it < 100; ++it) {
    double ga = -ridge * a, gb = 0, haa = ridge, hab = 0, hbb = 0;
    for (std::size_t i = 0; i < scores.size(); ++i) {
      const double p = logistic(a * scores[i] + b), r = (correct[i] ? 1.0 : 0.0) - p, w = p * (1 - p);
      ga += r * scores[i];
      gb += r;
      haa += w * scores[i] * scores[i];
      hab += w * scores[i];
      hbb += w;
    }
    const double det = haa * hbb - hab * hab;
    if (!(det > 1e-12))
      break;
    const double da = (hbb * ga - hab * gb) / det, db = (haa * gb - hab * ga) / det;
    a += da;
    b += db;
    if (std::abs(da) < 1e-9 && std::abs(db) < 1e-9)
      break;
  }
  ScoreCalibration c;
  c.slope = a;
  c.offset = b;
  c.fitted = std::isfinite(a) && std::isfinite(b);
  if (!c.fitted)
    throw Error("score calibration: the fit did not converge");
  c.samples = int(scores.size());
  return c;
}

std::vector<ReliabilityBin> reliabilityDiagram(const std::vector<double>& probabilities,
                                               const std::vector<bool>& correct, int bins)
{
  if (probabilities.size() != correct.size())
    throw Error("reliability diagram: " + std::to_string(probabilities.size()) + " probabilities but " +
                std::to_string(correct.size()) + " labels");
  if (bins < 1)
    throw Error("reliability diagram: bins must be at least 1, got " + std::to_string(bins));
  std::vector<ReliabilityBin> out(static_cast<std::size_t>(bins));
  for (int k = 0; k < bins; ++k) {
    out[std::size_t(k)].lower = double(k) / bins;
    out[std::size_t(k)].upper = double(k + 1) / bins;
  }
  for (std::size_t i = 0; i < probabilities.size(); ++i) {
    const double p = std::clamp(std::isfinite(probabilities[i]) ? probabilities[i] : 0.0, 0.0, 1.0);
    ReliabilityBin& bin = out[std::size_t(std::min(bins - 1, int(p * bins)))];
    ++bin.count;
    bin.mean_predicted += p;
    bin.observed += correct[i] ? 1 : 0;
  }
  for (auto& bin : out)
    if (bin.count > 0) {
      bin.mean_predicted /= bin.count;
      bin.observed /= bin.count;
    }
  return out;
}

} // namespace hocp
