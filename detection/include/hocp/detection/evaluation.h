#pragma once
// Detection evaluated the way BOP evaluates localization (issue 19): per image, every
// object's estimates are matched to its annotated instances best confidence first, an
// estimate right when its error (ADD, or ADI for a symmetric object) is at most 0.1 of the
// diameter. Plain structs, so that the numbers a tool reports and a test checks come from
// one definition.
#include <map>
#include <vector>

namespace hocp {

/** \brief One image's annotated instances and a method's estimates, the errors computed. */
struct ImageEstimates {
  /** \brief An annotated instance. */
  struct Truth {
    int obj_id = 0;         ///< BOP object id
    double visib_fract = 0; ///< BOP's visible fraction
  };
  /** \brief An estimated instance. */
  struct Estimate {
    int obj_id = 0;        ///< BOP object id
    double confidence = 0; ///< what ranks and thresholds it
    double score = 0;      ///< the raw score (what a calibration is fitted on)
    /// Error against each annotated instance (index into `truth`), in diameters; ignored for
    /// instances of other objects.
    std::vector<double> errors;
  };
  ///@{
  int scene_id = 0, im_id = 0; ///< which image
  ///@}
  std::vector<Truth> truth;        ///< the annotated instances (scene_gt.json order)
  std::vector<Estimate> estimates; ///< the method's, any order
  double seconds = 0;              ///< the method's time for the image
};

/** \brief The matching of one image: per estimate, the instance it is matched to (-1: none),
 *  best confidence first, each to the free instance of its object with the smallest error
 *  if that is at most max_error. */
std::vector<int> matchEstimates(const ImageEstimates& image, double max_error = 0.1);

/** \brief The localization task on one image: per annotated instance (index into `truth`),
 *  whether one of the n best estimates of its object is matched to it (n: that object's
 *  targets in the image). Instances below min_visib are false: they are no targets. */
std::vector<bool> localizationFound(const ImageEstimates& image, double max_error = 0.1, double min_visib = 0.1);

/** \brief Recall of the localization task: per image and object, the first n estimates by
 *  confidence where n is the number of annotated instances with visib_fract >= min_visib
 *  (the targets), matched to them. */
struct LocalizationStats {
  int targets = 0; ///< annotated instances with visib_fract >= min_visib
  int found = 0;   ///< of them, matched to an estimate
  /** \brief found / targets (0 without targets). */
  double recall() const { return targets ? double(found) / targets : 0; }
  std::map<int, std::pair<int, int>> per_object;      ///< obj_id -> (found, targets)
  std::vector<std::pair<int, int>> per_visibility{3}; ///< < 0.5, 0.5-0.8, >= 0.8: (found, targets)
};
/** \brief The localization task's recall over `images` (see LocalizationStats). */
LocalizationStats localizationStats(const std::vector<ImageEstimates>& images, double max_error = 0.1,
                                    double min_visib = 0.1);

/** \brief The detection task at one confidence threshold: every estimate at or above it. */
struct DetectionPoint {
  double threshold = 0;    ///< confidences at or above it are returned
  int true_positives = 0;  ///< matched to a target
  int false_positives = 0; ///< matched to nothing (estimates matched to an instance below min_visib count neither way)
  int targets = 0;         ///< annotated instances with visib_fract >= min_visib
  /** \brief true / all returned (1 when none is returned). */
  double precision() const
  {
    return true_positives + false_positives ? double(true_positives) / (true_positives + false_positives) : 1.0;
  }
  /** \brief true positives / targets (0 without targets). */
  double recall() const { return targets ? double(true_positives) / targets : 0; }
};
/** \brief The detection task at `threshold`. */
DetectionPoint detectionAt(const std::vector<ImageEstimates>& images, double threshold, double max_error = 0.1,
                           double min_visib = 0.1);
/** \brief The lowest of the estimates' confidences such that every threshold from it up has
 *  at least `precision` (none does: just above the highest confidence). Infinity without
 *  estimates. */
double thresholdForPrecision(const std::vector<ImageEstimates>& images, double precision, double max_error = 0.1,
                             double min_visib = 0.1);

} // namespace hocp
