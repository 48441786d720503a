#pragma once
// Private to the eval module: the baseline factories and the helpers they share.
#include <hocp/eval/method.h>

namespace hocp::eval::detail {

std::unique_ptr<RegistrationMethod> makeIcpMethod();
std::unique_ptr<RegistrationMethod> makePclPpfMethod(bool refine_icp);
/** refine: 0 none, 1 OpenCV's ICP (registerModelToScene), 2 PCL ICP (refineIcp). */
std::unique_ptr<RegistrationMethod> makeCvPpfMethod(int refine);
std::unique_ptr<RegistrationMethod> makeFpfhSacMethod();

using CloudXYZ = pcl::PointCloud<pcl::PointXYZ>;
using CloudPN = pcl::PointCloud<pcl::PointNormal>;

/** \brief Voxel-grid centroids (leaf in metres). */
CloudXYZ::Ptr downsample(const CloudXYZ& cloud, double leaf);
/** \brief Voxel-grid for points with normals; normals are re-normalised, degenerate ones
 *  dropped. */
CloudPN::Ptr downsample(const CloudPN& cloud, double leaf);

/** \brief The crop downsampled to `leaf`, with normals estimated within `radius` over the
 *  full-resolution crop and oriented towards the camera (origin). Points whose normal
 *  could not be estimated are dropped, so the result is dense. */
CloudPN::Ptr sceneWithNormals(const CloudXYZ& crop, double leaf, double radius);

struct RefineResult {
  Pose pose = Pose::Identity();
  bool converged = false;
};

/** \brief PCL point-to-point ICP of the crop onto the model surface samples (scene to
 *  model, so that the unseen back of the model attracts nothing), from `initial`, with a
 *  correspondence distance halved from `start_distance` (relative to the diameter) down
 *  to 0.02. Crop points farther than 0.5 + start_distance diameters from the initial
 *  model centre are ignored. Use a large start (0.25) from a rough guess, a small one
 *  (0.1) to refine a good pose: a large one lets the table pull a correct pose away. */
RefineResult refineIcp(const ObjectModel& model, const CloudXYZ& crop, const Pose& initial,
                       double start_distance = 0.1);

/** \brief Fraction of the crop points (downsampled to 0.01 diameter) within
 *  0.03 diameter of the posed model samples: a score comparable across methods. */
double supportScore(const ObjectModel& model, const CloudXYZ& crop, const Pose& pose);

/** \brief Centre of the model's bounding box (model frame). */
Eigen::Vector3d modelCentre(const ObjectModel& model);

} // namespace hocp::eval::detail
