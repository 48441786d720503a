#pragma once
// The two image comparisons of inference: clutter removal with a rendered hypothesis
// (paper eq. 10) and how well a rendered hypothesis explains a crop.
#include <hocp/registration/ihf_options.h>
#include <hocp/core/camera.h>

#include <Eigen/Core>

#include <vector>

namespace hocp {

/** \brief Clutter removal of paper eq. 10: of the box-sized organized points `in`, keeps
 *  those with gamma psi1 < z < beta psi2, where [gamma, beta] is the depth range of the
 *  rendered hypothesis (and, with silhouette_mask, inside its dilated silhouette); the rest
 *  become NaN. \return false (and leaves `out` = `in`) if the hypothesis renders nothing. */
bool removeClutter(const std::vector<Eigen::Vector3f>& in, const Box& box, const DepthImage& rendered,
                   const LabelImage& rendered_labels, const IhfOptions& options, std::vector<Eigen::Vector3f>& out);

/** \brief How well a rendered hypothesis explains a crop, in [0, 1]: over the box pixels
 *  the hypothesis covers and the crop has depth for, the mean of max(0, 1 - (r / tol)^2)
 *  with r the depth residual. Occluders in front count as misses. 0 if nothing overlaps.
 *  \param crop box-sized organized points (NaN = no depth)
 *  \param box the crop's box in the image
 *  \param rendered the hypothesis rendered on the full image (0 = not covered)
 *  \param tolerance scale of the depth residual r (metres) */
double depthFit(const std::vector<Eigen::Vector3f>& crop, const Box& box, const DepthImage& rendered, double tolerance);

} // namespace hocp
