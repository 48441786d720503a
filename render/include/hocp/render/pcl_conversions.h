#pragma once
// Depth images to PCL types. Kept out of the renderer's header so that code which only
// renders does not compile PCL's point-type headers.
#include <hocp/core/camera.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <memory>
#include <string>

namespace pcl {
class RangeImagePlanar; // <pcl/range_image/range_image_planar.h>: 1.5 s of every includer's build
} // namespace pcl

namespace hocp {

/** \brief Organized cloud (width x height), metres, NaN where depth is 0; is_dense false. */
pcl::PointCloud<pcl::PointXYZ>::Ptr depthToCloud(const DepthImage& depth, const Intrinsics& K);

/** \brief Only the valid points inside `box` (unorganized, dense). */
pcl::PointCloud<pcl::PointXYZ>::Ptr depthToCloud(const DepthImage& depth, const Intrinsics& K, const Box& box);

/** \brief A pcl::RangeImagePlanar with the same intrinsics (include
 *  <pcl/range_image/range_image_planar.h> to use it). PCL's planar range image samples
 *  pixels at integer coordinates, so cx, cy are shifted by pixel_center. */
std::shared_ptr<pcl::RangeImagePlanar> depthToRangeImagePlanar(const DepthImage& depth, const Intrinsics& K);

/** \brief The x, y, z points of a PCD file, organized as stored. The header is read and
 *  checked first (PCL's loader can crash on a file that is not a PCD, and allocates what a
 *  header claims): the file must exist, be a PCD with x, y and z fields, and hold no more
 *  points than its size allows. \throws hocp::Error naming `what` and `path`. */
pcl::PointCloud<pcl::PointXYZ> loadPcdXyz(const std::string& path, const std::string& what);

} // namespace hocp
