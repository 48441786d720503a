// Explicit instantiations of pcl::IterativeHoughForestRegistration and pcl::ProjectiveIcpRegistration,
// and their helpers (the intrinsics fit, the projection box, the samples to refine with).
#include <hocp/registration/impl/ihf_registration.hpp>

#include <Eigen/Dense>

namespace hocp::detail {

std::shared_ptr<const SurfaceSamples> refinementSamples(const IhfModel* forest)
{
  if (!forest || forest->fromCloud() || forest->mesh.triangles.empty())
    return nullptr;
  return std::make_shared<const SurfaceSamples>(sampleSurface(forest->mesh, 4000, 1));
}

Box boxOfProjection(const std::vector<Eigen::Vector3f>& points, const Eigen::Matrix4d& pose, const Intrinsics& K,
                    const Box& fallback)
{
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const auto& p : points) {
    const Eigen::Vector4d q = pose * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
    if (!(q.z() > 0))
      continue;
    const Eigen::Vector2d uv = K.project(q.head<3>());
    x0 = std::min(x0, uv.x());
    y0 = std::min(y0, uv.y());
    x1 = std::max(x1, uv.x());
    y1 = std::max(y1, uv.y());
  }
  if (!(x1 > x0) || !(y1 > y0) || !std::isfinite(x0 + x1 + y0 + y1))
    return fallback;
  const double mx = 0.1 * (x1 - x0), my = 0.1 * (y1 - y0);
  return Box{int(std::floor(x0 - mx)), int(std::floor(y0 - my)), int(std::ceil(x1 - x0 + 2 * mx)),
             int(std::ceil(y1 - y0 + 2 * my))};
}

DepthImage depthOfOrganized(const std::vector<Eigen::Vector3f>& pts, int width, int height)
{
  DepthImage d(width, height, 0.f);
  for (std::size_t i = 0; i < pts.size() && i < d.data.size(); ++i)
    if (pts[i].allFinite() && pts[i].z() > 0)
      d.data[i] = pts[i].z();
  return d;
}

} // namespace hocp::detail

template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ>;
template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZRGB>;
template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZRGBA>;
template class pcl::IterativeHoughForestRegistration<pcl::PointXYZRGB, pcl::PointXYZRGB>;

#include <hocp/registration/impl/projective_icp_registration.hpp>

template class pcl::ProjectiveIcpRegistration<pcl::PointXYZ>;
template class pcl::ProjectiveIcpRegistration<pcl::PointXYZRGB>;
template class pcl::ProjectiveIcpRegistration<pcl::PointXYZRGBA>;
