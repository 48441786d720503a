#include <hocp/render/pcl_conversions.h>

#include <limits>

namespace hocp {

pcl::PointCloud<pcl::PointXYZ>::Ptr depthToCloud(const DepthImage& depth, const Intrinsics& K)
{
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>(depth.width, depth.height);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x) {
      const float z = depth(x, y);
      auto& p = cloud->at(x, y);
      if (z > 0 && std::isfinite(z)) {
        const Eigen::Vector3d q = K.backproject(x, y, z);
        p.x = float(q.x());
        p.y = float(q.y());
        p.z = z;
      }
      else
        p.x = p.y = p.z = nan;
    }
  cloud->is_dense = false;
  return cloud;
}

pcl::PointCloud<pcl::PointXYZ>::Ptr depthToCloud(const DepthImage& depth, const Intrinsics& K,
                                                 const Box& box)
{
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  const Box b = box.clipped(depth.width, depth.height);
  for (int y = b.y; y < b.y + b.height; ++y)
    for (int x = b.x; x < b.x + b.width; ++x) {
      const float z = depth(x, y);
      if (z > 0 && std::isfinite(z)) {
        const Eigen::Vector3d q = K.backproject(x, y, z);
        cloud->push_back(pcl::PointXYZ(float(q.x()), float(q.y()), z));
      }
    }
  cloud->is_dense = true;
  return cloud;
}

pcl::RangeImagePlanar::Ptr depthToRangeImagePlanar(const DepthImage& depth, const Intrinsics& K)
{
  auto ri = std::make_shared<pcl::RangeImagePlanar>();
  // RangeImagePlanar back-projects pixel x with (x - cx): shift the principal point so
  // that it sees the same rays as our pixel-centre convention.
  ri->setDepthImage(depth.data.data(), depth.width, depth.height,
                    float(K.cx - K.pixel_center), float(K.cy - K.pixel_center), float(K.fx),
                    float(K.fy));
  return ri;
}

} // namespace hocp
