#pragma once
// The samples of the posed object that the camera sees: the one helper of refineProjective()
// and scoreOcclusionAware(), so that both look at the same surface.
#include <hocp/refine/projective_icp.h>

#include <vector>

namespace hocp::detail {

/** \brief A surface sample in the camera frame and the pixel it projects to. */
struct VisibleSample {
  Eigen::Vector3d point;  ///< camera frame, metres
  Eigen::Vector3d normal; ///< camera frame, unit
  int x = 0, y = 0;       ///< pixel
};

/** \brief The mean of the samples (model frame): the centre the pool turns candidates
 *  about and whose motion ends the refinement. */
Eigen::Vector3d sampleCentre(const SurfaceSamples& model);

/** \brief The samples facing the camera at `pose`, projecting into the image, and not hidden
 *  by the object itself: a coarse z-buffer of the samples (4-pixel cells) keeps those
 *  within 0.1 diameter of the nearest in their cell. `grid` is scratch memory. */
void visibleSamples(const SurfaceSamples& model, const Pose& pose, const Intrinsics& K, double diameter,
                    std::vector<VisibleSample>& out, std::vector<float>& grid);

} // namespace hocp::detail
