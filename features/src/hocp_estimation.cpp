// Explicit instantiations of pcl::HoCPEstimation for the point types the project uses.
#include <hocp/features/impl/hocp_estimation.hpp>

#include <pcl/features/impl/feature.hpp>

#define HOCP_INSTANTIATE_ALL(IN)                                                                                       \
  template class pcl::HoCPEstimation<IN, pcl::HoCPSignature128>;                                                       \
  template class pcl::HoCPEstimation<IN, pcl::HoCPSignature256>;                                                       \
  template class pcl::HoCPEstimation<IN, pcl::HoCPSignature512>;
HOCP_INSTANTIATE_ALL(pcl::PointXYZ)
HOCP_INSTANTIATE_ALL(pcl::PointXYZI)
HOCP_INSTANTIATE_ALL(pcl::PointXYZRGB)
HOCP_INSTANTIATE_ALL(pcl::PointXYZRGBA)
HOCP_INSTANTIATE_ALL(pcl::PointNormal)
