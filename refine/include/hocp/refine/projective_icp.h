#pragma once
// Refinement on the depth image itself (doc/refine.md): point-to-plane ICP whose pairs come
// from projecting the object's visible surface samples into the image (projective data
// association), so no k-d tree is built. A few hundred pairs per iteration and a few
// iterations: a fraction of a millisecond per hypothesis on LM-O crops.
#include <hocp/refine/surface_samples.h>
#include <hocp/core/camera.h>

#include <Eigen/Core>

#include <vector>

namespace hocp {

/** \brief Options of refineProjective(); distances are fractions of the diameter. */
struct ProjectiveIcpOptions {
  int max_iterations = 20;   ///< Gauss-Newton steps at most
  int coarse_iterations = 5; ///< the first steps use coarse_points pairs at most
  int coarse_points = 150;   ///< point budget of the coarse steps
  int fine_points = 500;     ///< point budget of the later steps
  /// The coarse steps pair a sample with the nearest scene point (3D) among the pixels
  /// within this many pixels of its own (every window_step-th pixel), which widens the
  /// basin when the start is off sideways; the later steps take the pixel itself.
  int coarse_window = 8;
  int window_step = 4;                  ///< pixel step of the coarse window search
  double max_distance = 0.3;            ///< pairs farther apart are dropped (first step)
  double min_distance = 0.03;           ///< the pairing distance shrinks to this (x 0.7 a step)
  double huber = 0.01;                  ///< robust weights: residuals beyond this are down-weighted
  int min_pairs = 20;                   ///< fewer pairs: stop, not converged
  double converged_rotation_deg = 0.02; ///< an update smaller than this (and below) ends it
  double converged_translation = 1e-4;  ///< the object's centre moving less: fraction of the diameter
};

/** \brief The outcome of refineProjective(). */
struct ProjectiveIcpResult {
  Pose pose = Pose::Identity(); ///< refined model-to-camera pose (the start when no step was taken)
  bool converged = false;       ///< the last update was below the thresholds
  int iterations = 0;           ///< steps taken
  int pairs = 0;                ///< pairs of the last step
  double rms = 0;               ///< weighted point-to-plane residual of the last step (metres)
};

/** \brief Point-to-plane ICP of the object onto the depth image inside `box`, from `initial`.
 *  Each step takes the samples visible at the current pose (facing the camera, not hidden
 *  by the object itself), projects them into the image, pairs each with the point the depth
 *  image has at that pixel, and solves the linearised 6-DoF step with Huber weights. Never
 *  throws: an empty sample set, no depth or too few pairs return the start, not converged.
 *  Deterministic and thread-safe (no state). */
ProjectiveIcpResult refineProjective(const SurfaceSamples& model, double diameter, const DepthImage& depth,
                                     const Intrinsics& K, const Box& box, const Pose& initial,
                                     const ProjectiveIcpOptions& options = {});

} // namespace hocp
