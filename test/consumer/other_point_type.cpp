// A point type the installed library does not instantiate: PCL_NO_PRECOMPILE makes the
// header bring the template bodies, as with PCL's own classes.
#define PCL_NO_PRECOMPILE
#include <hocp/features/hocp_estimation.h>

#include <pcl/common/io.h>

pcl::PointCloud<pcl::HoCPSignature128> describeAsLabelled(const pcl::PointCloud<pcl::PointXYZ>& cloud, double diameter)
{
  pcl::PointCloud<pcl::PointXYZL>::Ptr labelled(new pcl::PointCloud<pcl::PointXYZL>);
  pcl::copyPointCloud(cloud, *labelled);
  for (auto& p : *labelled)
    p.label = 7;
  pcl::HoCPEstimation<pcl::PointXYZL, pcl::HoCPSignature128> hocp;
  hocp.setInputCloud(labelled);
  hocp.setModelDiameter(diameter);
  hocp.setPatchStride(8);
  pcl::PointCloud<pcl::HoCPSignature128> out;
  hocp.compute(out);
  return out;
}
