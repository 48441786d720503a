#pragma once
// Kinect v1 (structured light) depth sensor model applied to a clean rendered depth image.
//
// Every part can be switched off, and all randomness comes from a counter-based hash of
// (seed, part, pixel), so the output depends only on the input image and the options:
// it is identical across runs, platforms and thread counts.
//
// Order of the parts (each reads the clean image unless said otherwise):
//  1. projector shadow   (clean depth; see below)
//  2. grazing angles     (normals from the clean depth)
//  3. lateral jitter     (edge pixels take the depth of a pixel up to ~1 px away)
//  4. axial noise        (Gaussian, sigma(z) = a + b (z - z0)^2, Nguyen et al. 2012)
//  5. quantisation       (disparity rounded to integer units: the depth step is c z^2)
//  6. range limits       (no depth outside [min_depth, max_depth])
//  7. random dropouts    (independent per pixel)
//
// Projector shadow. The IR projector sits at (baseline, 0, 0) in the camera frame (+x, to
// the right in the image). A camera pixel gets no depth when the projector's ray to the
// surface point it sees is blocked. Because the baseline is along x, that ray projects
// onto the pixel's own image row, and along the row its inverse depth is linear:
// 1/z_ray(u') = 1/z(u) + (u' - u) / (fx * baseline). So in disparity units
// d = fx * baseline / z the pixel u is shadowed iff some pixel u' > u on the same row has
// d(u') - u' > d(u) - u (+ a small tolerance). This is the projector's z-buffer test done
// on the camera's depth image (a right-to-left running maximum per row, O(width)); it
// needs no scene re-rendering and works for any depth image (also a meshed real scan).
// Its only blind spots: occluders outside the image to the right, and occluders hidden
// from the camera itself, which in practice are rare with a 7.5 cm baseline. Shadows
// therefore appear on the -x (left) side of foreground objects.
#include <hocp/core/camera.h>

#include <cstdint>

namespace hocp {

/** \brief Parameters of the Kinect v1 model (see the file comment for the parts and
 *  their order). doc/dataset.md gives the source of each default and how the model
 *  compares with the real LM-O frames. */
struct KinectV1Options {
  std::uint64_t seed = 1; ///< every random draw is a hash of (seed, part, pixel)

  /// Projector shadow (see the file comment).
  bool projector_shadow = true;
  double baseline = 0.075;           ///< projector offset along +x, metres
  double shadow_tolerance_px = 0.25; ///< occluder must be nearer by this much (px)

  /// Missing depth where the surface is seen at a grazing angle.
  bool grazing_dropout = true;
  double grazing_start_deg = 75; ///< dropout probability 0 below this angle ...
  double grazing_full_deg = 88;  ///< ... rising linearly to 1 at this angle
  int normal_step_px = 2;        ///< normals from neighbours this many pixels away

  /// Lateral jitter at depth discontinuities.
  bool lateral_jitter = true;
  double lateral_sigma_px = 0.6; ///< std. dev. of the pixel shift at edges
  double edge_jump = 0.02;       ///< a jump > edge_jump * z to a 4-neighbour is an edge

  /// Axial noise, sigma(z) = noise_sigma0 + noise_sigma2 * (z - noise_z0)^2 (metres).
  bool axial_noise = true;
  double noise_sigma0 = 0.0012; ///< metres, sigma at noise_z0
  double noise_sigma2 = 0.0019; ///< metres per metre^2
  double noise_z0 = 0.4;        ///< metres

  /// Disparity quantisation: depth step ~ quantisation_coefficient * z^2.
  bool quantisation = true;
  /// 1/m. 0.0029: step 2.9 mm at 1 m, 2 mm at 0.83 m, 11.6 mm at 2 m, measured on the real
  /// PCL Kinect v1 scan (hocp_check_sensor, doc/dataset.md); the theoretical value for a
  /// 7.5 cm baseline, f = 580 px and 1/8 px disparity units is 0.0029 too.
  double quantisation_coefficient = 0.0029;

  /// Working range.
  bool range_limits = true;
  ///@{
  double min_depth = 0.4, max_depth = 4.0; ///< metres; no depth outside
  ///@}

  /// Independent random missing pixels.
  bool random_dropout = true;
  double dropout_probability = 0.003; ///< per pixel

  /** \brief All parts off: applyKinectV1 returns its input unchanged. */
  static KinectV1Options none();
  /** \brief Throws hocp::Error naming the first unusable parameter. */
  void validate() const;
};

/** \brief Depth quantised to the disparity grid: z -> 1 / (c round(1 / (c z))). */
double quantiseKinectDepth(double z, double coefficient);

/** \brief sigma(z) of the axial noise for the given options (metres). */
double kinectAxialSigma(double z, const KinectV1Options& options);

/** \brief Pixels the projector does not illuminate (1 = shadowed), see the file comment.
 *  Pixels without depth are never marked. */
Image<std::uint8_t> projectorShadowMask(const DepthImage& depth, const Intrinsics& K, double baseline,
                                        double tolerance_px = 0.25);

/** \brief Angle (degrees) between the surface normal estimated from the depth image and
 *  the viewing ray; NaN where it cannot be estimated (no depth or isolated pixel). */
Image<float> viewingAngleDeg(const DepthImage& depth, const Intrinsics& K, double edge_jump = 0.02, int step_px = 1);

/** \brief Applies the sensor model to a clean depth image (metres, 0 = no depth).
 *  Deterministic for a given seed. \throws hocp::Error on bad options or a size mismatch. */
DepthImage applyKinectV1(const DepthImage& clean, const Intrinsics& K, const KinectV1Options& options);

} // namespace hocp
