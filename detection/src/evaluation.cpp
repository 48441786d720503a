#include <hocp/detection/evaluation.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

namespace hocp {

namespace {

/** Estimate indices of `image`, best confidence first (ties: the order given). */
std::vector<std::size_t> byConfidence(const ImageEstimates& image)
{
  std::vector<std::size_t> order(image.estimates.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return image.estimates[a].confidence > image.estimates[b].confidence;
  });
  return order;
}

int visibilityBin(double v) { return v < 0.5 ? 0 : v < 0.8 ? 1 : 2; }

/** Matches the estimates in `order` (best first) greedily: each to the free instance of its
 *  object with the smallest error, if at most max_error. */
std::vector<int> matchInOrder(const ImageEstimates& image, const std::vector<std::size_t>& order, double max_error)
{
  std::vector<int> match(image.estimates.size(), -1);
  std::vector<bool> taken(image.truth.size(), false);
  for (const std::size_t e : order) {
    const auto& est = image.estimates[e];
    int best = -1;
    double best_error = max_error;
    for (std::size_t t = 0; t < image.truth.size() && t < est.errors.size(); ++t)
      if (!taken[t] && image.truth[t].obj_id == est.obj_id && est.errors[t] <= best_error) {
        best = int(t);
        best_error = est.errors[t];
      }
    if (best >= 0) {
      taken[std::size_t(best)] = true;
      match[e] = best;
    }
  }
  return match;
}

} // namespace

std::vector<int> matchEstimates(const ImageEstimates& image, double max_error)
{
  return matchInOrder(image, byConfidence(image), max_error);
}

std::vector<bool> localizationFound(const ImageEstimates& image, double max_error, double min_visib)
{
  std::map<int, int> wanted; // obj_id -> targets in this image
  for (const auto& t : image.truth)
    if (t.visib_fract >= min_visib)
      ++wanted[t.obj_id];
  std::map<int, int> used;
  std::vector<std::size_t> order;
  for (const std::size_t e : byConfidence(image)) {
    const int obj = image.estimates[e].obj_id;
    if (used[obj] < wanted[obj]) {
      ++used[obj];
      order.push_back(e);
    }
  }
  std::vector<bool> found(image.truth.size(), false);
  for (const int m : matchInOrder(image, order, max_error))
    if (m >= 0 && image.truth[std::size_t(m)].visib_fract >= min_visib)
      found[std::size_t(m)] = true;
  return found;
}

LocalizationStats localizationStats(const std::vector<ImageEstimates>& images, double max_error, double min_visib)
{
  LocalizationStats s;
  for (const auto& image : images) {
    const std::vector<bool> found = localizationFound(image, max_error, min_visib);
    for (std::size_t t = 0; t < image.truth.size(); ++t) {
      if (image.truth[t].visib_fract < min_visib)
        continue;
      const int f = found[t] ? 1 : 0;
      ++s.targets;
      s.found += f;
      auto& o = s.per_object[image.truth[t].obj_id];
      o.first += f;
      ++o.second;
      auto& v = s.per_visibility[std::size_t(visibilityBin(image.truth[t].visib_fract))];
      v.first += f;
      ++v.second;
    }
  }
  return s;
}

DetectionPoint detectionAt(const std::vector<ImageEstimates>& images, double threshold, double max_error,
                           double min_visib)
{
  DetectionPoint p;
  p.threshold = threshold;
  for (const auto& image : images) {
    for (const auto& t : image.truth)
      p.targets += t.visib_fract >= min_visib ? 1 : 0;
    std::vector<std::size_t> order;
    for (const std::size_t e : byConfidence(image))
      if (image.estimates[e].confidence >= threshold)
        order.push_back(e);
    const std::vector<int> match = matchInOrder(image, order, max_error);
    for (const std::size_t e : order) {
      if (match[e] < 0)
        ++p.false_positives;
      else if (image.truth[std::size_t(match[e])].visib_fract >= min_visib)
        ++p.true_positives;
    }
  }
  return p;
}

double thresholdForPrecision(const std::vector<ImageEstimates>& images, double precision, double max_error,
                             double min_visib)
{
  std::vector<double> confidences;
  for (const auto& image : images)
    for (const auto& e : image.estimates)
      confidences.push_back(e.confidence);
  if (confidences.empty())
    return std::numeric_limits<double>::infinity();
  std::sort(confidences.begin(), confidences.end(), std::greater<>());
  confidences.erase(std::unique(confidences.begin(), confidences.end()), confidences.end());
  // From the highest down, as long as every threshold keeps the precision.
  double lowest = std::nextafter(confidences.front(), std::numeric_limits<double>::infinity());
  for (const double c : confidences) {
    if (detectionAt(images, c, max_error, min_visib).precision() < precision)
      break;
    lowest = c;
  }
  return lowest;
}

} // namespace hocp
