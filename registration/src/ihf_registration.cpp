// Explicit instantiations of pcl::IterativeHoughForestRegistration and pcl::ProjectiveIcpRegistration,
// and the samples a forest's poses are refined with.
#include <hocp/registration/impl/ihf_registration.hpp>

#include <Eigen/Dense>

namespace hocp {

std::shared_ptr<const SurfaceSamples> refinementSamples(const IhfModel& forest)
{
  if (forest.fromCloud() || forest.mesh.triangles.empty())
    return nullptr;
  return std::make_shared<const SurfaceSamples>(sampleSurface(forest.mesh, 4000, 1));
}

} // namespace hocp

template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ>;
template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZRGB>;
template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZRGBA>;
template class pcl::IterativeHoughForestRegistration<pcl::PointXYZRGB, pcl::PointXYZRGB>;

#include <hocp/registration/impl/projective_icp_registration.hpp>

template class pcl::ProjectiveIcpRegistration<pcl::PointXYZ>;
template class pcl::ProjectiveIcpRegistration<pcl::PointXYZRGB>;
template class pcl::ProjectiveIcpRegistration<pcl::PointXYZRGBA>;
