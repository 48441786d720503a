#pragma once
// Detection without a box (issue 19): every instance of every known object in a depth
// image. Proposals from the image alone (proposals.h), each registered by the forests whose
// object fits its size, the forest's hypotheses refined on the depth image and ranked by
// the occlusion-aware score (hocp/refine), one answer per instance (hypotheses that explain
// the same pixels suppressed, across objects too), and a confidence: the score mapped to
// the probability of a correct pose (calibration.h). Plain C++; PCL only in the .cpp.
#include <hocp/detection/calibration.h>
#include <hocp/detection/proposals.h>
#include <hocp/refine/hypothesis_pool.h>
#include <hocp/registration/ihf_estimator.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace hocp {

/** \brief Options of Detector. */
struct DetectorOptions {
  ProposalOptions proposals; ///< where to look
  /// The forest's inference per proposal: the initial registration only (k = 0). The pool
  /// refinement after it does what the iterations would: on the 51 LM-O tune frames k = 0
  /// and k = 2 found 0.833 and 0.828 of the targets (3 / 1 targets, p 0.62), k = 0 in 0.89
  /// of the time per image (doc/detection.md).
  IhfOptions ihf = defaultInference();
  PoolOptions pool; ///< the hypotheses' refinement and score
  /// Instances whose confidence is below this are not returned (DetectionResult::candidates
  /// keeps them). With a calibration it is a probability; uncalibrated, the score. 0.8: on
  /// the 51 LM-O tune frames precision stays at 0.95 or more from a score of 0.805 up
  /// (doc/detection.md), and the calibration fitted there gives that score p = 0.83.
  double min_confidence = 0.8;
  /// A candidate whose explained pixels are covered by better instances' for more than this
  /// fraction of its own is suppressed (one answer per instance, across objects).
  double suppression_overlap = 0.3;
  int min_explained_pixels = 40; ///< a pose that explains fewer pixels is not an instance
  /// An object is tried in a region's own box only if the box's larger side is between
  /// these multiples of the object's projected diameter at the region's depth (windows of
  /// the object's size cover larger regions).
  double min_box_ratio = 0.3;
  double max_box_ratio = 2.0; ///< see min_box_ratio
  /// The pixels a pose explains: its rendered silhouette where the scene's depth is within
  /// this fraction of the diameter of the rendered depth.
  double explain_tolerance = 0.05;
  /// After the instances of the proposals are found, their pixels are taken out and what
  /// is left of their regions is registered again, this many times (objects that touch).
  int explain_rounds = 2;

  /** \brief The inference options a proposal gets by default (IhfOptions with k = 0). */
  static IhfOptions defaultInference();
};

/** \brief One detected instance, or a candidate that did not become one. */
struct DetectedInstance {
  int object = 0;               ///< index of the object (Detector::addObject() order)
  int obj_id = 0;               ///< the id it was added with
  std::string name;             ///< the forest's object name
  Pose pose = Pose::Identity(); ///< model to camera
  double score = 0;             ///< occlusion-aware score of the refined pose over the whole image
  double confidence = 0;        ///< the calibrated probability of a correct pose (the score if uncalibrated)
  bool calibrated = false;      ///< confidence is a calibrated probability
  int proposal = 0;             ///< index into DetectionResult::proposals
  int round = 0;                ///< 0: found in the first proposals; r: in what round r left of a region
  /// Image-sized: 1 where the posed object is rendered and the scene's depth agrees with it.
  Image<std::uint8_t> explained;
  int explained_pixels = 0; ///< ones in `explained`
  Box explained_box;        ///< their bounding box (empty: none)
};

/** \brief What Detector::detect() found, and how. */
struct DetectionResult {
  std::vector<DetectedInstance> instances; ///< one per instance, best confidence first
  /// The best pose of every (proposal, object) registration, best confidence first, with
  /// `explained` filled only for those that reached suppression; instances are copies of
  /// some of them.
  std::vector<DetectedInstance> candidates;
  Regions regions;                 ///< the segmentation behind the proposals
  std::vector<Proposal> proposals; ///< every proposal
  int registrations = 0;           ///< forest registrations run (proposal, object pairs)
  ///@{
  double seconds = 0, seconds_proposals = 0, seconds_registration = 0, seconds_suppression = 0; ///< wall clock
  ///@}
  ///@{
  /// Of seconds_registration: the forest's passes (IhfResult::seconds) and the pools'
  /// refinement and scoring.
  double seconds_forest = 0, seconds_refine = 0;
  ///@}
};

/** \brief Finds the instances of several objects in depth images, each object by its
 *  trained forest. Thread-safe after the objects are added: detect() is const. */
class Detector {
public:
  /** \brief A detector with no objects yet. \throws hocp::Error for invalid options. */
  explicit Detector(const DetectorOptions& options = {});
  /** \brief Adds an object: its forest (trained from a mesh) and the calibration of its
   *  scores (none: the confidence is the score). \throws hocp::Error for a null or
   *  point-cloud forest (the refinement needs the mesh's surface normals). */
  void addObject(int obj_id, std::shared_ptr<const IhfModel> forest, const ScoreCalibration& calibration = {});
  /** \brief The objects added. */
  std::size_t objects() const { return objects_.size(); }
  /** \brief The options. */
  const DetectorOptions& options() const { return options_; }

  /** \brief Every instance in `depth` (metres, 0 = no depth). Never throws for bad data: an
   *  image of another size than K, or without depth, gives no instances. */
  DetectionResult detect(const DepthImage& depth, const Intrinsics& K) const;

private:
  struct Object;
  /** Whether object k is tried in proposal p: a window of its size, or a region box of about its size. */
  bool tries(const Object& obj, std::size_t k, const Proposal& p, const Regions& regions, const Intrinsics& K) const;
  /** Object k's forest on `forest_input` inside `box`, its pool refined on `search`, the
   *  best member scored on `depth` over the whole image; the times added to `timing`. */
  std::optional<DetectedInstance> registerProposal(std::size_t k, const DepthImage& forest_input,
                                                   const DepthImage& search, const DepthImage& depth,
                                                   const Intrinsics& K, const Box& box, DetectionResult& timing) const;
  /** Candidates [first, end) best first into `instances`: each above the threshold whose
   *  explained pixels the `taken` ones cover little; takes its pixels. */
  void suppress(std::vector<DetectedInstance>& candidates, std::size_t first, const DepthImage& depth,
                const Intrinsics& K, Image<std::uint8_t>& taken, std::vector<DetectedInstance>& instances) const;
  std::vector<std::shared_ptr<const Object>> objects_;
  DetectorOptions options_;
};

} // namespace hocp
