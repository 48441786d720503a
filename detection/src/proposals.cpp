#include <hocp/detection/proposals.h>

#include <pcl/features/integral_image_normal.h>
#include <pcl/point_types.h>
#include <pcl/segmentation/euclidean_cluster_comparator.h>
#include <pcl/segmentation/organized_connected_component_segmentation.h>
#include <pcl/segmentation/organized_multi_plane_segmentation.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace hocp {

namespace {

/** The depth image as an organized PCL cloud (NaN where there is no usable depth). */
pcl::PointCloud<pcl::PointXYZ>::Ptr organizedCloud(const DepthImage& depth, const Intrinsics& K, double max_depth)
{
  const std::vector<Eigen::Vector3f> points = depthToPoints(depth, K);
  auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>(std::uint32_t(K.width), std::uint32_t(K.height));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[i];
    const bool usable = std::isfinite(p.z()) && p.z() > 0 && p.z() <= max_depth;
    (*cloud)[i] = usable ? pcl::PointXYZ(p.x(), p.y(), p.z()) : pcl::PointXYZ(nan, nan, nan);
  }
  cloud->is_dense = false;
  return cloud;
}

/** Marks the dominant planes' points (and every point within the margin of one) as kPlane
 *  in `labels` and NaN in the cloud. Returns the number of planes removed. A plane counts
 *  when its inliers cover min_plane_pixels: the table, a wall, not an object's face. */
int removePlanes(pcl::PointCloud<pcl::PointXYZ>& cloud, const ProposalOptions& o, Image<int>& labels)
{
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  pcl::IntegralImageNormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setNormalEstimationMethod(ne.COVARIANCE_MATRIX);
  ne.setMaxDepthChangeFactor(0.02f);
  ne.setNormalSmoothingSize(10.0f);
  const auto shared = pcl::PointCloud<pcl::PointXYZ>::ConstPtr(&cloud, [](const auto*) {});
  ne.setInputCloud(shared);
  ne.compute(*normals);

  pcl::OrganizedMultiPlaneSegmentation<pcl::PointXYZ, pcl::Normal, pcl::Label> mps;
  mps.setMinInliers(unsigned(std::max(3, o.min_plane_pixels)));
  mps.setAngularThreshold(o.plane_angle_deg * M_PI / 180.0);
  mps.setDistanceThreshold(o.plane_distance);
  mps.setInputNormals(normals);
  mps.setInputCloud(shared);
  std::vector<pcl::ModelCoefficients> planes;
  std::vector<pcl::PointIndices> inliers;
  mps.segment(planes, inliers);

  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t k = 0; k < planes.size(); ++k) {
    const auto& c = planes[k].values;
    if (c.size() < 4)
      continue;
    const Eigen::Vector3f n(c[0], c[1], c[2]);
    const float norm = n.norm();
    if (!(norm > 0))
      continue;
    for (const int i : inliers[k].indices)
      labels.data[std::size_t(i)] = Regions::kPlane;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const Eigen::Vector3f p = cloud[i].getVector3fMap();
      if (std::isfinite(p.z()) && std::abs(n.dot(p) + c[3]) / norm <= o.plane_margin)
        labels.data[i] = Regions::kPlane;
    }
  }
  for (std::size_t i = 0; i < cloud.size(); ++i)
    if (labels.data[i] == Regions::kPlane)
      cloud[i] = pcl::PointXYZ(nan, nan, nan);
  return int(planes.size());
}

double median(std::vector<float> v)
{
  if (v.empty())
    return 0;
  const auto mid = v.begin() + std::ptrdiff_t(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

} // namespace

Regions segmentRegions(const DepthImage& depth, const Intrinsics& K, const ProposalOptions& o)
{
  Regions r;
  if (K.width <= 0 || K.height <= 0 || depth.width != K.width || depth.height != K.height || depth.empty())
    return r;
  r.labels = Image<int>(K.width, K.height, 0);
  auto cloud = organizedCloud(depth, K, o.max_depth);
  r.planes = removePlanes(*cloud, o, r.labels);

  // Connected components of what is left: neighbours closer than neighbour_distance (3D)
  // join; removed and missing points are NaN, which the segmentation skips.
  auto comparator = pcl::make_shared<pcl::EuclideanClusterComparator<pcl::PointXYZ, pcl::Label>>();
  comparator->setInputCloud(cloud);
  comparator->setDistanceThreshold(float(o.neighbour_distance), false);
  pcl::OrganizedConnectedComponentSegmentation<pcl::PointXYZ, pcl::Label> components(comparator);
  components.setInputCloud(cloud);
  pcl::PointCloud<pcl::Label> component_labels;
  std::vector<pcl::PointIndices> members;
  components.segment(component_labels, members);

  for (const auto& m : members) {
    if (int(m.indices.size()) < o.min_region_pixels)
      continue;
    const int label = int(r.boxes.size()) + 1;
    int x0 = K.width, y0 = K.height, x1 = -1, y1 = -1;
    std::vector<float> z;
    z.reserve(m.indices.size());
    for (const int i : m.indices) {
      const int x = i % K.width, y = i / K.width;
      x0 = std::min(x0, x);
      y0 = std::min(y0, y);
      x1 = std::max(x1, x);
      y1 = std::max(y1, y);
      r.labels.data[std::size_t(i)] = label;
      z.push_back((*cloud)[std::size_t(i)].z);
    }
    r.boxes.push_back({x0, y0, x1 - x0 + 1, y1 - y0 + 1});
    r.pixels.push_back(int(m.indices.size()));
    r.depths.push_back(median(std::move(z)));
  }
  return r;
}

std::vector<Proposal> proposeBoxes(const Regions& regions, const Intrinsics& K, const std::vector<double>& diameters,
                                   const ProposalOptions& o)
{
  std::vector<Proposal> out;
  const auto grow = [&](double cx, double cy, double w, double h) {
    const double gw = w * (1 + 2 * o.box_margin), gh = h * (1 + 2 * o.box_margin);
    Box b{int(std::floor(cx - gw / 2)), int(std::floor(cy - gh / 2)), int(std::ceil(gw)), int(std::ceil(gh))};
    return b.clipped(K.width, K.height);
  };
  // Pixels of `label` inside box b, and their median depth.
  const auto statistics = [&](const Box& b, int label, Proposal& p) {
    for (int y = b.y; y < b.y + b.height; ++y)
      for (int x = b.x; x < b.x + b.width; ++x)
        if (regions.labels(x, y) == label)
          ++p.pixels;
    p.depth = regions.depths[std::size_t(label - 1)];
  };
  const double max_pixels = o.max_region_fraction * double(K.width) * double(K.height);
  for (std::size_t k = 0; k < regions.boxes.size(); ++k) {
    const int label = int(k) + 1;
    if (regions.pixels[k] > max_pixels)
      continue; // a surface, not an object
    const Box& rb = regions.boxes[k];
    Proposal own;
    own.region = label;
    own.box = grow(rb.x + rb.width / 2.0, rb.y + rb.height / 2.0, rb.width, rb.height);
    statistics(own.box, label, own);
    if (!own.box.empty())
      out.push_back(own);
    const double z = regions.depths[k];
    if (!(z > 0))
      continue;
    for (std::size_t obj = 0; obj < diameters.size(); ++obj) {
      const double side = K.fx * diameters[obj] / z; // the object's projected diameter
      if (!(side >= 4) || std::max(rb.width, rb.height) <= o.window_above * side)
        continue;
      const double step = std::max(2.0, o.window_stride * side);
      // Window centres over the region's box, the first and last half a window inside it.
      const auto centres = [&](int start, int length) {
        std::vector<double> c;
        const double first = start + std::min(side, double(length)) / 2,
                     last = start + length - std::min(side, double(length)) / 2;
        for (double v = first; v <= last + 1e-9; v += step)
          c.push_back(v);
        if (c.empty() || last - c.back() > 0.25 * step)
          c.push_back(last);
        return c;
      };
      for (const double cy : centres(rb.y, rb.height))
        for (const double cx : centres(rb.x, rb.width)) {
          Proposal w;
          w.region = label;
          w.window_for = int(obj);
          w.box = grow(cx, cy, side, side);
          statistics(w.box, label, w);
          // A window that holds little of the region shows only its fringe.
          if (!w.box.empty() && w.pixels >= std::max(o.min_region_pixels, int(0.15 * side * side)))
            out.push_back(w);
        }
    }
  }
  return out;
}

} // namespace hocp
