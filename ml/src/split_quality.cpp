#include <hocp/ml/split_quality.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace hocp::ml {

double Moments3::logDetCovariance(double reg) const
{
  if (n <= 0)
    return 0;
  const Eigen::Vector3d mean = sum / n;
  Eigen::Matrix3d cov = outer / n - mean * mean.transpose();
  cov.diagonal().array() += reg;
  const double det = cov.determinant();
  // Rounding can make a rank-deficient covariance slightly negative: floor at the
  // regulariser's own determinant.
  return std::log(std::max(det, reg * reg * reg));
}

Eigen::Quaternionf meanRotation(const std::vector<Eigen::Quaternionf>& q, const std::vector<int>& subset)
{
  if (subset.empty())
    return Eigen::Quaternionf::Identity();
  const Eigen::Vector4d ref = q[subset[0]].coeffs().cast<double>();
  Eigen::Vector4d acc = Eigen::Vector4d::Zero();
  for (int i : subset) {
    const Eigen::Vector4d c = q[i].coeffs().cast<double>();
    acc += ref.dot(c) < 0 ? -c : c;
  }
  if (acc.norm() < 1e-12)
    return q[subset[0]];
  Eigen::Quaternionf m;
  m.coeffs() = acc.normalized().cast<float>();
  return m;
}

Eigen::Vector3d rotationLog(const Eigen::Quaternionf& mean, const Eigen::Quaternionf& q)
{
  Eigen::Quaterniond d = mean.cast<double>().conjugate() * q.cast<double>();
  if (d.w() < 0)
    d.coeffs() = -d.coeffs();
  const double s = d.vec().norm();
  if (s < 1e-12)
    return 2.0 * d.vec(); // first order
  const double angle = 2.0 * std::atan2(s, d.w());
  return d.vec() * (angle / s);
}

namespace {

// What both split measures share: the samples in response order...
std::vector<int> responseOrder(const std::vector<float>& responses, std::vector<float>& sorted)
{
  std::vector<int> order(responses.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return responses[a] < responses[b]; });
  sorted.resize(responses.size());
  for (std::size_t k = 0; k < order.size(); ++k)
    sorted[k] = responses[order[k]];
  return order;
}

// ... and the scan over the thresholds: gain(left) scores the split that sends the first
// `left` samples of that order left; both children need min_child samples.
template <typename Gain>
SplitScore bestOfThresholds(const std::vector<float>& sorted, const std::vector<float>& thresholds, int min_child,
                            Gain gain)
{
  SplitScore best;
  const int n = int(sorted.size());
  for (float tau : thresholds) {
    const int left = int(std::upper_bound(sorted.begin(), sorted.end(), tau) - sorted.begin());
    if (left < min_child || n - left < min_child)
      continue;
    const double g = gain(left);
    if (g > best.gain) {
      best.gain = g;
      best.threshold = tau;
      best.left_count = left;
    }
  }
  return best;
}

} // namespace

SplitScore bestThreshold(const std::vector<float>& responses, const std::vector<Eigen::Vector3d>& offsets,
                         const std::vector<Eigen::Vector3d>& rotation_logs, const std::vector<float>& thresholds,
                         int min_child, double offset_reg, double rotation_reg)
{
  const std::size_t n = responses.size();
  if (n == 0 || offsets.size() != n || rotation_logs.size() != n)
    return {};
  std::vector<float> sorted;
  const std::vector<int> order = responseOrder(responses, sorted);
  // Prefix moments in response order.
  std::vector<Moments3> po(n + 1), pr(n + 1);
  for (std::size_t k = 0; k < n; ++k) {
    po[k + 1] = po[k];
    po[k + 1].add(offsets[order[k]]);
    pr[k + 1] = pr[k];
    pr[k + 1].add(rotation_logs[order[k]]);
  }
  const double parent = po[n].logDetCovariance(offset_reg) + pr[n].logDetCovariance(rotation_reg);
  return bestOfThresholds(sorted, thresholds, min_child, [&](int left) {
    const Moments3 ro = po[n] - po[left], rr = pr[n] - pr[left];
    const double wl = double(left) / n, wr = double(n - left) / n;
    const double children = wl * (po[left].logDetCovariance(offset_reg) + pr[left].logDetCovariance(rotation_reg)) +
                            wr * (ro.logDetCovariance(offset_reg) + rr.logDetCovariance(rotation_reg));
    return parent - children;
  });
}

namespace {
double binaryEntropy(double foreground, double n)
{
  if (n <= 0)
    return 0;
  const double p = foreground / n;
  if (p <= 0 || p >= 1)
    return 0;
  return -(p * std::log(p) + (1 - p) * std::log(1 - p));
}
} // namespace

SplitScore bestClassThreshold(const std::vector<float>& responses, const std::vector<std::uint8_t>& foreground,
                              const std::vector<float>& thresholds, int min_child)
{
  const std::size_t n = responses.size();
  if (n == 0 || foreground.size() != n)
    return {};
  std::vector<float> sorted;
  const std::vector<int> order = responseOrder(responses, sorted);
  std::vector<double> fg_prefix(n + 1, 0.0); // object samples among the first k in response order
  for (std::size_t k = 0; k < n; ++k)
    fg_prefix[k + 1] = fg_prefix[k] + (foreground[order[k]] ? 1 : 0);
  const double parent = binaryEntropy(fg_prefix[n], double(n));
  return bestOfThresholds(sorted, thresholds, min_child, [&](int left) {
    const double right = double(n - left);
    return parent - (double(left) / n * binaryEntropy(fg_prefix[left], left) +
                     right / n * binaryEntropy(fg_prefix[n] - fg_prefix[left], right));
  });
}

} // namespace hocp::ml
