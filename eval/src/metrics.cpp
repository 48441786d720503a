#include <hocp/eval/metrics.h>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace hocp::eval {

struct ModelPoints::Tree {
  pcl::KdTreeFLANN<pcl::PointXYZ> kdtree;
};

ModelPoints::ModelPoints(std::vector<Eigen::Vector3f> points) : points_(std::move(points))
{
  if (points_.empty())
    return;
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(points_.size());
  for (const auto& p : points_)
    cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  auto tree = std::make_shared<Tree>();
  tree->kdtree.setSortedResults(false);
  tree->kdtree.setInputCloud(cloud);
  tree_ = std::move(tree);
}

double ModelPoints::add(const Pose& gt, const Pose& est) const
{
  if (points_.empty())
    return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (const auto& p : points_) {
    const Eigen::Vector3d x = p.cast<double>();
    sum += ((gt * x) - (est * x)).norm();
  }
  return sum / double(points_.size());
}

double ModelPoints::adi(const Pose& gt, const Pose& est) const
{
  if (points_.empty())
    return std::numeric_limits<double>::quiet_NaN();
  // |R_gt y + t_gt - (R_est x + t_est)| = |y - gt^-1 est x|: the tree stays in the model
  // frame and the estimated points are mapped into it.
  const Pose rel = gt.inverse() * est;
  pcl::Indices idx(1);
  std::vector<float> d2(1);
  double sum = 0;
  for (const auto& p : points_) {
    const Eigen::Vector3d q = rel * p.cast<double>();
    const pcl::PointXYZ query(float(q.x()), float(q.y()), float(q.z()));
    if (tree_->kdtree.nearestKSearch(query, 1, idx, d2) < 1)
      return std::numeric_limits<double>::quiet_NaN();
    // Recompute in double from the neighbour for accuracy.
    sum += (points_[std::size_t(idx[0])].cast<double>() - q).norm();
  }
  return sum / double(points_.size());
}

double addError(const std::vector<Eigen::Vector3f>& points, const Pose& gt, const Pose& est)
{
  return ModelPoints(points).add(gt, est);
}

double adiError(const std::vector<Eigen::Vector3f>& points, const Pose& gt, const Pose& est)
{
  return ModelPoints(points).adi(gt, est);
}

double recall(const std::vector<double>& errors, const std::vector<double>& diameters, double z)
{
  if (errors.empty())
    return 0;
  std::size_t correct = 0;
  for (std::size_t i = 0; i < errors.size(); ++i)
    if (std::isfinite(errors[i]) && isCorrect(errors[i], diameters.at(i), z))
      ++correct;
  return double(correct) / double(errors.size());
}

PrCurve prCurve(std::vector<ScoredHypothesis> hyps, int num_targets)
{
  PrCurve curve;
  if (num_targets <= 0)
    return curve;
  std::stable_sort(hyps.begin(), hyps.end(),
                   [](const ScoredHypothesis& a, const ScoredHypothesis& b) { return a.score > b.score; });
  std::map<int, bool> matched;
  std::size_t accepted = 0, tp = 0;
  for (std::size_t i = 0; i < hyps.size();) {
    // Accept every hypothesis with this score together.
    std::size_t j = i;
    while (j < hyps.size() && hyps[j].score == hyps[i].score) {
      ++accepted;
      if (hyps[j].correct && !matched[hyps[j].target]) {
        matched[hyps[j].target] = true;
        ++tp;
      }
      ++j;
    }
    PrPoint p;
    p.score = hyps[i].score;
    p.precision = double(tp) / double(accepted);
    p.recall = double(tp) / double(num_targets);
    p.f1 = (p.precision + p.recall > 0) ? 2 * p.precision * p.recall / (p.precision + p.recall) : 0;
    curve.points.push_back(p);
    if (p.f1 > curve.max_f1) {
      curve.max_f1 = p.f1;
      curve.precision_at_max_f1 = p.precision;
      curve.recall_at_max_f1 = p.recall;
      curve.score_at_max_f1 = p.score;
    }
    i = j;
  }
  return curve;
}

const std::vector<std::string>& visibilityBinNames()
{
  static const std::vector<std::string> names{"lt0.5", "0.5-0.8", "ge0.8"};
  return names;
}

std::string visibilityBin(double v)
{
  if (v < 0.5)
    return "lt0.5";
  if (v < 0.8)
    return "0.5-0.8";
  return "ge0.8";
}

double percentile(std::vector<double> v, double q)
{
  if (v.empty())
    return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  q = std::clamp(q, 0.0, 100.0);
  const double pos = q / 100.0 * double(v.size() - 1);
  const std::size_t lo = std::size_t(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  const double f = pos - double(lo);
  return v[lo] + f * (v[hi] - v[lo]);
}

} // namespace hocp::eval
