#pragma once
// A score made into a probability (issue 19): the chance that a returned pose is correct
// (ADD or ADI <= 0.1 of the diameter), fitted by logistic regression on labelled scores
// (the tune frames), stored in a small JSON file beside the forests.
#include <string>
#include <vector>

namespace hocp {

/** \brief p(correct | score) = 1 / (1 + exp(-(slope * score + offset))). Unfitted (the
 *  default), probability() returns the score itself, clamped to [0, 1], and says so with
 *  fitted() false. */
struct ScoreCalibration {
  double slope = 0;    ///< of the logistic, per unit of score
  double offset = 0;   ///< of the logistic
  bool fitted = false; ///< slope and offset come from fitScoreCalibration()
  int samples = 0;     ///< labelled scores it was fitted on
  std::string source;  ///< where they came from (free text: frames, method, forests)

  /** \brief The probability that a pose with this score is correct. */
  double probability(double score) const;
  /** \brief Atomic write of the calibration as JSON ({"slope", "offset", "samples", "source"}).
   *  \throws hocp::Error naming the file when it cannot be written, or when not fitted. */
  void save(const std::string& path) const;
  /** \throws hocp::Error naming the file and the field for a missing, unreadable or
   *  malformed file (non-finite numbers, a missing key). */
  static ScoreCalibration load(const std::string& path);
};

/** \brief Logistic regression of `correct` on `scores` (Newton's method with a weak ridge
 *  on the slope, so that separable data give a steep but finite logistic).
 *  \throws hocp::Error when the sizes differ, a score is not finite, there are fewer than
 *  10 samples, or one of the two classes is missing (nothing to separate). */
ScoreCalibration fitScoreCalibration(const std::vector<double>& scores, const std::vector<bool>& correct);

/** \brief One bin of a reliability diagram: the predicted probabilities that fell in it
 *  and how often those poses were correct. */
struct ReliabilityBin {
  ///@{
  double lower = 0, upper = 0; ///< the bin's range of predicted probability
  ///@}
  int count = 0;             ///< predictions in the bin
  double mean_predicted = 0; ///< their mean predicted probability
  double observed = 0;       ///< the fraction of them that were correct
};

/** \brief The reliability diagram of `probabilities` against `correct` in `bins` equal
 *  bins of [0, 1] (empty bins have count 0). \throws hocp::Error when the sizes differ or
 *  bins < 1. */
std::vector<ReliabilityBin> reliabilityDiagram(const std::vector<double>& probabilities,
                                               const std::vector<bool>& correct, int bins = 10);

} // namespace hocp
