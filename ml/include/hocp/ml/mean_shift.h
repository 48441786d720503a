#pragma once
// Mode finding for Hough votes: weighted Gaussian mean shift on object-centre votes and
// geodesic-kernel mean shift on rotation (unit quaternion) votes.
#include <Eigen/Geometry>

#include <vector>

namespace hocp::ml {

/** \brief A mode of the object-centre votes. */
struct TranslationMode {
  Eigen::Vector3f position = Eigen::Vector3f::Zero(); ///< metres
  double mass = 0;                                    ///< kernel-weighted vote mass at the mode
};

/** \brief A mode of the rotation votes. */
struct RotationMode {
  Eigen::Quaternionf rotation = Eigen::Quaternionf::Identity(); ///< unit quaternion
  double mass = 0;                                              ///< kernel-weighted vote mass at the mode
};

/** \brief Mean-shift parameters (translationModes(), rotationModes()). */
struct MeanShiftOptions {
  double sigma = 0.01;     ///< kernel bandwidth: metres for translation, radians for rotation
  int max_seeds = 12;      ///< seeds: the densest cells of a coarse vote histogram (translation)
                           ///< or the heaviest votes (rotation)
  int max_iterations = 20; ///< per seed
  double tolerance = 1e-2; ///< stop when a step is below tolerance * sigma
  double cutoff = 3.0;     ///< votes beyond cutoff * sigma of a seed are ignored
};

/** \brief Modes of weighted 3D votes, strongest first; modes closer than sigma are
 *  merged. Empty if there are no votes or all weights are zero. */
std::vector<TranslationMode> translationModes(const std::vector<Eigen::Vector3f>& votes,
                                              const std::vector<float>& weights, const MeanShiftOptions& options);

/** \brief Modes of weighted rotation votes (q and -q are the same rotation), strongest
 *  first. The kernel is exp(-theta^2 / (2 sigma^2)) in the geodesic angle theta. */
std::vector<RotationMode> rotationModes(const std::vector<Eigen::Quaternionf>& votes, const std::vector<float>& weights,
                                        const MeanShiftOptions& options);

/** \brief Geodesic angle between two rotations, radians in [0, pi]. */
double rotationAngle(const Eigen::Quaternionf& a, const Eigen::Quaternionf& b);

} // namespace hocp::ml
