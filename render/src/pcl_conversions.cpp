#include <hocp/render/pcl_conversions.h>

#include <pcl/range_image/range_image_planar.h>

#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>
#include <limits>

namespace hocp {

pcl::PointCloud<pcl::PointXYZ>::Ptr depthToCloud(const DepthImage& depth, const Intrinsics& K)
{
  const std::vector<Eigen::Vector3f> points = depthToPoints(depth, K);
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>(depth.width, depth.height);
  for (std::size_t i = 0; i < points.size(); ++i)
    (*cloud)[i].getVector3fMap() = points[i]; // NaN where there is no depth
  cloud->is_dense = false;
  return cloud;
}

pcl::PointCloud<pcl::PointXYZ>::Ptr depthToCloud(const DepthImage& depth, const Intrinsics& K, const Box& box)
{
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  const Box b = box.clipped(depth.width, depth.height);
  if (b.empty())
    return cloud; // (depthToPoints reads an empty box as the whole image)
  for (const Eigen::Vector3f& p : depthToPoints(depth, K, b))
    if (std::isfinite(p.z()))
      cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  cloud->is_dense = true;
  return cloud;
}

std::shared_ptr<pcl::RangeImagePlanar> depthToRangeImagePlanar(const DepthImage& depth, const Intrinsics& K)
{
  auto ri = std::make_shared<pcl::RangeImagePlanar>();
  // RangeImagePlanar back-projects pixel x with (x - cx): shift the principal point so
  // that it sees the same rays as our pixel-centre convention.
  ri->setDepthImage(depth.data.data(), depth.width, depth.height, float(K.cx - K.pixel_center),
                    float(K.cy - K.pixel_center), float(K.fx), float(K.fy));
  return ri;
}

namespace {
// PCL's readHeader itself allocates what the header claims (points x point step, zeroed):
// a 100-byte file claiming 10^9 points costs 12 GB. So the header text is read here first,
// and its counts are checked against the file size before PCL sees it.
void checkPcdHeaderText(const std::string& path, std::uint64_t bytes, const std::string& name)
{
  std::ifstream f(path, std::ios::binary);
  std::string line, data;
  double width = 0, height = 1, points = 0, step = 0;
  std::vector<double> sizes, counts;
  std::size_t read = 0;
  while (data.empty() && read < 65536 && std::getline(f, line)) {
    read += line.size() + 1;
    std::istringstream ls(line);
    std::string key;
    if (!(ls >> key) || key[0] == '#')
      continue;
    if (key == "SIZE" || key == "COUNT") {
      auto& list = key == "SIZE" ? sizes : counts;
      list.clear();
      for (double v; ls >> v;)
        list.push_back(v);
    }
    else if (key == "WIDTH")
      ls >> width;
    else if (key == "HEIGHT")
      ls >> height;
    else if (key == "POINTS")
      ls >> points;
    else if (key == "DATA")
      ls >> data;
    else if (key != "VERSION" && key != "FIELDS" && key != "TYPE" && key != "VIEWPOINT")
      throw Error(name + ": not a PCD file ('" + key.substr(0, 24) + "' in its header)");
  }
  if (data.empty())
    throw Error(name + ": not a PCD file (no DATA line in its header)");
  for (std::size_t i = 0; i < sizes.size(); ++i)
    step += sizes[i] * (i < counts.size() ? counts[i] : 1.0);
  const double n = std::max(points, width * height);
  // ASCII: at least a byte per point; binary: the point step; LZF compresses by 100x at most.
  const double least = data == "ascii" ? n : data == "binary" ? n * step : n * step / 100;
  if (!(least <= double(bytes)))
    throw Error(name + ": the header claims " + std::to_string(std::uint64_t(std::min(n, 1e19))) +
                " points, more than the " + std::to_string(bytes) + "-byte file holds");
}
} // namespace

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
  if (!ec)
    checkPcdHeaderText(path, bytes, name);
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
