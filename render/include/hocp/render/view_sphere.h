#pragma once
// Camera poses around an object for training views: a subdivided icosahedron view sphere.
#include <hocp/core/camera.h>

#include <vector>

namespace hocp {

/** \brief Which camera poses sampleViewSphere() returns. */
struct ViewSphereOptions {
  int level = 2;                                    ///< icosahedron subdivisions: 0..3 -> 12, 42, 162, 642 dirs
  double min_elevation_deg = -10;                   ///< elevation above the object's x-y plane (+z is up)
  double max_elevation_deg = 90;                    ///< upper elevation limit (90: straight above)
  std::vector<double> rolls_deg{0};                 ///< in-plane rotations about the optical axis
  std::vector<double> radii{0.75};                  ///< camera distances to the centre (metres)
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(); ///< point the camera looks at (model frame)
};

/** \brief One training view: the pose and the sphere sample it came from. */
struct ViewPose {
  Pose object_to_camera;     ///< x_cam = R x_model + t
  Eigen::Vector3d direction; ///< unit vector from the centre to the camera (model frame)
  ///@{
  double roll_deg = 0, radius = 0; ///< roll about the optical axis (degrees), distance (metres)
  ///@}
  int direction_index = 0; ///< index into icosphereDirections(level)
};

/** \brief Unit vertices of the icosahedron subdivided `level` times (level 0..5). */
std::vector<Eigen::Vector3d> icosphereDirections(int level);

/** \brief The camera pose at `direction` (model frame, from centre to camera) and distance,
 *  looking at `centre`, image "up" (-y) towards the model's +z where possible, rotated by
 *  roll about the optical axis. */
Pose lookAtPose(const Eigen::Vector3d& direction, double radius, double roll_deg,
                const Eigen::Vector3d& centre = Eigen::Vector3d::Zero());

/** \brief Every (direction, roll, radius) combination that passes the elevation limits. */
std::vector<ViewPose> sampleViewSphere(const ViewSphereOptions& options);

} // namespace hocp
