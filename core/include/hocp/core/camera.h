#pragma once
// Pinhole camera, poses and images: the plain types every module shares.
// Units: lengths are metres everywhere in the C++ API (as in PCL). BOP files store
// millimetres; the BOP readers and writers convert at the file boundary.
#include <Eigen/Geometry>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

/** \brief HoCP: the iterative Hough forest with the Histogram of Control Points (Sahin et
 *  al., IROS 2016). Lengths are metres throughout; poses map model to camera frame. */
namespace hocp {

/** \brief Error thrown by the module for bad input (files, arguments, data). */
class Error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/** \brief Pinhole intrinsics. A pixel with index (i, j) is sampled at the continuous
 *  image coordinate (i + pixel_center, j + pixel_center), where a camera-frame point
 *  projects to u = fx x / z + cx. pixel_center = 0.5 is BOP's convention (its renderer
 *  reproduces BOP's bbox_obj exactly); 0 is the convention of clouds whose cx is
 *  (width - 1) / 2, such as PCL's Kinect captures. Rendering and back-projection use the
 *  same convention, so a rendered depth image back-projects onto the true surface. */
struct Intrinsics {
  ///@{
  double fx = 0, fy = 0, cx = 0, cy = 0; ///< focal lengths and principal point (pixels)
  ///@}
  ///@{
  int width = 0, height = 0; ///< image size (pixels)
  ///@}
  double pixel_center = 0.5; ///< where pixel (i, j) is sampled: (i, j) + pixel_center

  /** \brief The LM-O / Linemod Kinect (640x480). */
  static Intrinsics linemod();
  /** \brief Throws hocp::Error naming the field when the intrinsics are unusable. */
  void validate() const;

  /** \brief Image coordinates (u, v) of the camera-frame point p (z > 0). */
  Eigen::Vector2d project(const Eigen::Vector3d& p) const { return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy}; }
  /** \brief The camera-frame point seen at pixel (i, j) with depth z (along the axis). */
  Eigen::Vector3d backproject(double i, double j, double z) const
  {
    return {(i + pixel_center - cx) * z / fx, (j + pixel_center - cy) * z / fy, z};
  }
};

/** \brief Intrinsics that make an organized cloud's points (row-major, width x height,
 *  camera frame, metres; NaN or z <= 0 for none) project onto their pixels: least squares
 *  over the valid points, pixel_center 0 (PCL's convention). \throws hocp::Error if the
 *  points do not determine them (fewer than 10, or all on one row or column). */
Intrinsics fitIntrinsics(const std::vector<Eigen::Vector3f>& organized, int width, int height);

/** \brief Rigid transform x_cam = R x_model + t (metres). */
using Pose = Eigen::Isometry3d;

/** \brief A dense row-major image. */
template <typename T>
struct Image {
  ///@{
  int width = 0, height = 0; ///< size in pixels
  ///@}
  std::vector<T> data; ///< width x height values, row by row

  Image() = default;
  /** \brief A w x h image with every pixel set to fill. */
  Image(int w, int h, T fill = T{}) : width(w), height(h), data(std::size_t(w) * h, fill) {}
  /** \brief Pixel (x, y): column x, row y (not bounds-checked). */
  T& operator()(int x, int y) { return data[std::size_t(y) * width + x]; }
  /** \brief Pixel (x, y): column x, row y (not bounds-checked). */
  const T& operator()(int x, int y) const { return data[std::size_t(y) * width + x]; }
  /** \brief Whether (x, y) is a pixel of the image. */
  bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < width && y < height; }
  /** \brief No pixels. */
  bool empty() const { return data.empty(); }
};

/** \brief Depth along the optical axis in metres; 0 means no measurement. */
using DepthImage = Image<float>;
/** \brief Per-pixel instance label: 0 background, otherwise the RenderItem's label. */
using LabelImage = Image<std::uint16_t>;

/** \brief Axis-aligned pixel box, BOP style: x, y of the top-left pixel, width, height. */
struct Box {
  ///@{
  int x = 0, y = 0, width = 0, height = 0; ///< top-left pixel and size (pixels)
  ///@}
  /** \brief No pixel: width or height <= 0. */
  bool empty() const { return width <= 0 || height <= 0; }
  /** \brief The part of the box inside a w x h image (may be empty). */
  Box clipped(int w, int h) const;
};

/** \brief The median of the valid depths (finite, > 0) of `depth`, metres; 0 when none is. */
double medianValidDepth(const DepthImage& depth);

/** \brief Depth that is most likely in the wrong unit is refused, naming `what` and the unit
 *  it probably is: a median over 20 m is millimetres given as metres (or a depth scale 1000x
 *  too large); one under 0.05 m is metres stored where millimetres were expected (or a
 *  depth scale 1000x too small). No depth sensor measures either. A median of 0 (no valid
 *  depth) passes: the caller reports an empty input in its own words.
 *  \throws hocp::Error */
void checkDepthUnits(double median_depth_m, const std::string& what);

/** \brief Back-projects a depth crop into an organized point set (box.width x box.height,
 *  row-major, camera frame; NaN where depth is 0 or not finite). An empty box means the
 *  whole image; a box partly outside it is clipped. The one back-projection of a depth
 *  image: depthToCloud() and the estimators read it. */
std::vector<Eigen::Vector3f> depthToPoints(const DepthImage& depth, const Intrinsics& K, Box box = {});

/** \brief The pixel box of `points` (model frame) seen at `pose`: the pixels that the
 *  extreme projections fall in, after growing the extent by `grow` times its width and
 *  height on each side; not clipped to the image. Empty when there is no finite point, or when a point lies behind the camera
 *  or within 5 cm of its plane (an object at the camera has no box). The one projected
 *  box: the PCL wrappers' box from a guess and the apps' boxes read it. */
Box projectedBox(const std::vector<Eigen::Vector3f>& points, const Pose& pose, const Intrinsics& K, double grow = 0);

/** \brief The depth image (z; 0 where a point is not finite or not in front of the camera)
 *  of an organized point set, row-major, width x height: the inverse of depthToPoints().
 *  \throws hocp::Error if there are not width x height points. */
DepthImage pointsToDepth(const std::vector<Eigen::Vector3f>& organized, int width, int height);

} // namespace hocp
