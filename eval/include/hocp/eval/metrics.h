#pragma once
// Pose-error metrics (Hinterstoisser et al. ACCV 2012) and the benchmark's statistics:
// ADD / ADI, correctness at z * diameter, recall, the PR curve over pooled scored
// hypotheses with its maximum F1, visibility bins and time percentiles.
// Lengths in metres, like the rest of the API.
#include <hocp/core/camera.h>

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

namespace hocp::eval {

/** \brief The points of one object's evaluation model (e.g. the vertices of its
 *  models_eval mesh), in the model frame, metres. Builds its k-d tree once, so ADI over
 *  many poses of the same object costs one tree. Copyable (the tree is shared). */
class ModelPoints {
public:
  ModelPoints() = default;
  /** \brief Takes the points (model frame, metres) and builds the k-d tree. */
  explicit ModelPoints(std::vector<Eigen::Vector3f> points);

  /** \brief The model points. */
  const std::vector<Eigen::Vector3f>& points() const { return points_; }
  /** \brief No points. */
  bool empty() const { return points_.empty(); }

  /** \brief ADD: mean over x of |(R_gt x + t_gt) - (R_est x + t_est)|. */
  double add(const Pose& gt, const Pose& est) const;
  /** \brief ADI: mean over x1 of min over x2 of |(R_gt x2 + t_gt) - (R_est x1 + t_est)|
   *  (nearest neighbour through a k-d tree on the model points). */
  double adi(const Pose& gt, const Pose& est) const;
  /** \brief adi() if symmetric, add() otherwise (the benchmark's rule). */
  double error(const Pose& gt, const Pose& est, bool symmetric) const
  {
    return symmetric ? adi(gt, est) : add(gt, est);
  }

private:
  struct Tree;
  std::vector<Eigen::Vector3f> points_;
  std::shared_ptr<const Tree> tree_;
};

/** \brief Free-function forms (build a tree per call for ADI). */
double addError(const std::vector<Eigen::Vector3f>& points, const Pose& gt, const Pose& est);
/** \brief ModelPoints::adi() with a tree built for this call. */
double adiError(const std::vector<Eigen::Vector3f>& points, const Pose& gt, const Pose& est);

/** \brief Correct iff error <= z * diameter (z = 0.10 BOP, 0.08 the paper). */
inline bool isCorrect(double error, double diameter, double z) { return error <= z * diameter; }

/** \brief Fraction of errors (one per target, +inf or NaN for "no pose") that are correct
 *  at z * diameter. errors and diameters have the same length; 0 if there are none. */
double recall(const std::vector<double>& errors, const std::vector<double>& diameters, double z);

/** \brief One scored hypothesis of the pooled set. target indexes the ground-truth target;
 *  correct says whether its pose error is within the threshold. */
struct ScoredHypothesis {
  int target = 0;       ///< index of the target it belongs to
  double score = 0;     ///< the method's confidence
  bool correct = false; ///< pose error within the threshold
};

/** \brief One point of a PR curve. */
struct PrPoint {
  double score = 0;     ///< acceptance threshold: hypotheses with score >= this accepted
  double precision = 0; ///< TP / accepted
  double recall = 0;    ///< TP / number of targets
  double f1 = 0;        ///< 2PR / (P + R)
};

/** \brief A PR curve and its best F1 (prCurve()). */
struct PrCurve {
  std::vector<PrPoint> points; ///< by decreasing score threshold
  double max_f1 = 0;           ///< best F1 over the points (0 if none)
  ///@{
  double precision_at_max_f1 = 0, recall_at_max_f1 = 0, score_at_max_f1 = 0; ///< at the best F1
  ///@}
};

/** \brief The PR curve over pooled hypotheses: sorted by decreasing score; a hypothesis is
 *  a true positive if it is correct and its target has not been matched by a
 *  higher-scored hypothesis (each target matched once), otherwise a false positive.
 *  Hypotheses with equal scores are accepted together (one curve point per distinct
 *  score). F1 = 2PR / (P + R); max_f1 is its maximum over the points (0 if none). */
PrCurve prCurve(std::vector<ScoredHypothesis> hypotheses, int num_targets);

/** \brief Visibility bins of the benchmark: "lt0.5", "0.5-0.8", "ge0.8". */
const std::vector<std::string>& visibilityBinNames();
/** \brief The bin of a visible fraction: below 0.5, 0.5 to below 0.8, 0.8 and above. */
std::string visibilityBin(double visib_fract);

/** \brief Percentile q in [0, 100] with linear interpolation between order statistics
 *  (numpy's default); median = percentile(v, 50). NaN for an empty vector. */
double percentile(std::vector<double> values, double q);
/** \brief percentile(values, 50). */
inline double median(std::vector<double> values) { return percentile(std::move(values), 50); }

} // namespace hocp::eval
