#pragma once
// Split quality of a Hough-forest node (method.md section 5): information gain from
// Gaussian differential entropies of the offset votes and of the rotation votes
// (log map about the node's mean rotation), evaluated for every threshold of one
// template in a single sorted pass with prefix sums.
#include <Eigen/Geometry>

#include <cstdint>
#include <vector>

namespace hocp::ml {

/** \brief Running first and second moments of 3-vectors. */
struct Moments3 {
  double n = 0;                                    ///< count
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();   ///< sum of v
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero(); ///< sum of v v^T

  /** \brief Adds one vector. */
  void add(const Eigen::Vector3d& v)
  {
    n += 1;
    sum += v;
    outer += v * v.transpose();
  }
  /** \brief The moments of the set difference (o a subset of this). */
  Moments3 operator-(const Moments3& o) const { return {n - o.n, sum - o.sum, outer - o.outer}; }
  /** \brief log det of the covariance plus reg * I (reg keeps tiny sets finite). */
  double logDetCovariance(double reg) const;
};

/** \brief Mean of unit quaternions (sign-aligned, normalised average): the rotation the
 *  log maps of a node are taken about. */
Eigen::Quaternionf meanRotation(const std::vector<Eigen::Quaternionf>& q, const std::vector<int>& subset);

/** \brief Angle-axis vector (radians) of mean^-1 * q, the shortest way round. */
Eigen::Vector3d rotationLog(const Eigen::Quaternionf& mean, const Eigen::Quaternionf& q);

/** \brief The best threshold of one template (bestThreshold()). */
struct SplitScore {
  double gain = -1e300; ///< information gain; -inf-ish if no threshold was valid
  float threshold = 0;  ///< go left iff response <= threshold
  int left_count = 0;   ///< samples going left at that threshold
};

/** \brief The best threshold among `thresholds` for samples with the given responses.
 *  offsets and rotation_logs are per sample (same order as responses). A threshold is
 *  valid when both children get at least min_child samples. Regularisers are variances
 *  added to the diagonals: offset_reg in m^2, rotation_reg in rad^2. */
SplitScore bestThreshold(const std::vector<float>& responses, const std::vector<Eigen::Vector3d>& offsets,
                         const std::vector<Eigen::Vector3d>& rotation_logs, const std::vector<float>& thresholds,
                         int min_child, double offset_reg, double rotation_reg);

/** \brief The best threshold among `thresholds` by the foreground/background entropy:
 *  gain = H(parent) - sum over the children of their share times H(child), with H the
 *  binary entropy of the foreground fraction. foreground[i] is 1 for object samples. */
SplitScore bestClassThreshold(const std::vector<float>& responses, const std::vector<std::uint8_t>& foreground,
                              const std::vector<float>& thresholds, int min_child);

} // namespace hocp::ml
