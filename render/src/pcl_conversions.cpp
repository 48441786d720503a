#include <hocp/render/pcl_conversions.h>

#include <pcl/io/pcd_io.h>

#include <filesystem>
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

pcl::PointCloud<pcl::PointXYZ> loadPcdXyz(const std::string& path, const std::string& what)
{
  const std::string name = what + " '" + path + "'";
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(name + ": no such file");
  const auto bytes = std::filesystem::file_size(path, ec);
  pcl::PCLPointCloud2 header;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0, data_type = 0;
  unsigned int data_idx = 0;
  if (ec || pcl::PCDReader().readHeader(path, header, origin, orientation, version, data_type, data_idx) < 0)
    throw Error(name + ": not a PCD file (its header cannot be read)");
  bool xyz[3] = {false, false, false};
  for (const auto& f : header.fields)
    for (int i = 0; i < 3; ++i)
      xyz[i] = xyz[i] || f.name == std::string(1, char('x' + i));
  if (!xyz[0] || !xyz[1] || !xyz[2])
    throw Error(name + ": the PCD file has no x, y and z fields");
  const std::uint64_t points = std::uint64_t(header.width) * header.height;
  if (points == 0)
    throw Error(name + ": the PCD file holds no points");
  // Every point takes at least a byte (ASCII "0\n" per field), binary ones point_step bytes
  // (compressed ones are checked by PCL against their stored sizes).
  const std::uint64_t least = data_type == 1 ? points * header.point_step : data_type == 0 ? points : 0;
  if (least > bytes)
    throw Error(name + ": the header claims " + std::to_string(points) + " points, more than the " +
                std::to_string(bytes) + "-byte file holds");
  pcl::PointCloud<pcl::PointXYZ> cloud;
  if (pcl::io::loadPCDFile(path, cloud) < 0)
    throw Error(name + ": the PCD file is damaged (its points cannot be read)");
  return cloud;
}

} // namespace hocp
