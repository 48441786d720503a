#pragma once
// The ICP refinement the baselines use (pcl-ppf+icp, fpfh-sac+icp, ...), public so that
// other methods (ihf+icp) refine exactly the same way.
#include <hocp/eval/method.h>

namespace hocp::eval {

/** \brief The outcome of refineWithIcp(). */
struct IcpRefinement {
  Pose pose = Pose::Identity(); ///< refined model-to-camera pose
  bool converged = false;       ///< PCL's hasConverged()
  double score = 0; ///< fraction of crop points supported by the posed model
};

/** \brief PCL point-to-point ICP of the crop onto the model's surface samples from
 *  `initial`, with a shrinking correspondence distance relative to the diameter. */
IcpRefinement refineWithIcp(const ObjectModel& model, const pcl::PointCloud<pcl::PointXYZ>& crop,
                            const Pose& initial);

} // namespace hocp::eval
