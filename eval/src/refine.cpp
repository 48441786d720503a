#include <hocp/eval/refine.h>

#include "baselines.h"

namespace hocp::eval {

IcpRefinement refineWithIcp(const ObjectModel& model, const pcl::PointCloud<pcl::PointXYZ>& crop,
                            const Pose& initial)
{
  const detail::RefineResult r = detail::refineIcp(model, crop, initial);
  IcpRefinement out;
  out.pose = r.pose;
  out.converged = r.converged;
  out.score = detail::supportScore(model, crop, r.pose);
  return out;
}

} // namespace hocp::eval
