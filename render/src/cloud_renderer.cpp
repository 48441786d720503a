#include <hocp/render/cloud_renderer.h>
#include <hocp/render/pcl_conversions.h>

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/range_image/range_image_planar.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

namespace hocp {

Eigen::AlignedBox3f PointCloudModel::bounds() const
{
  Eigen::AlignedBox3f b;
  for (const auto& p : points)
    b.extend(p);
  return b;
}

double PointCloudModel::diameter() const
{
  Mesh m;
  m.vertices = points;
  return m.diameter();
}

void PointCloudModel::validate() const
{
  const std::string what = "point-cloud model '" + name + "'";
  if (points.size() < kMinPoints)
    throw Error(what + " has " + std::to_string(points.size()) + " points; at least " + std::to_string(kMinPoints) +
                " are needed to stand for a surface");
  for (const auto& p : points)
    if (!p.allFinite())
      throw Error(what + " has a non-finite point");
  if (!(spacing > 0) || !std::isfinite(spacing))
    throw Error(what + ": point spacing " + std::to_string(spacing) + " is not positive (all points coincide?)");
  const double extent = bounds().diagonal().norm();
  if (spacing > extent)
    throw Error(what + ": point spacing " + std::to_string(spacing) + " exceeds the model's extent " +
                std::to_string(extent));
}

double estimatePointSpacing(const std::vector<Eigen::Vector3f>& points)
{
  if (points.size() < 2)
    return 0;
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(points.size());
  for (const auto& p : points)
    cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(cloud);
  const std::size_t samples = std::min<std::size_t>(2000, points.size());
  const double step = double(points.size()) / double(samples);
  std::vector<double> nn;
  nn.reserve(samples);
  constexpr int kNeighbours = 8; // enough to step over a few duplicates of the query
  pcl::Indices idx(kNeighbours);
  std::vector<float> d2(kNeighbours);
  for (std::size_t s = 0; s < samples; ++s) {
    const std::size_t i = std::size_t(double(s) * step);
    const int n = tree.nearestKSearch((*cloud)[i], kNeighbours, idx, d2);
    for (int k = 0; k < n; ++k)
      if (d2[std::size_t(k)] > 0) {
        nn.push_back(std::sqrt(double(d2[std::size_t(k)])));
        break;
      }
  }
  if (nn.empty())
    return 0;
  std::nth_element(nn.begin(), nn.begin() + std::ptrdiff_t(nn.size() / 2), nn.end());
  return nn[nn.size() / 2];
}

PointCloudModel makePointCloudModel(const std::vector<Eigen::Vector3f>& points, const std::string& name, double scale)
{
  PointCloudModel m;
  m.name = name;
  m.points.reserve(points.size());
  for (const auto& p : points)
    if (p.allFinite())
      m.points.push_back(p * float(scale));
  if (m.points.empty())
    throw Error("point-cloud model '" + name + "' has no finite point (" + std::to_string(points.size()) +
                " points, all NaN or infinite)");
  if (m.points.size() < PointCloudModel::kMinPoints)
    throw Error("point-cloud model '" + name + "' has " + std::to_string(m.points.size()) +
                " finite points; at least " + std::to_string(PointCloudModel::kMinPoints) + " are needed");
  m.spacing = estimatePointSpacing(m.points);
  m.validate();
  return m;
}

PointCloudModel loadPointCloudModel(const std::string& path, LengthUnit unit)
{
  if (!std::ifstream(path).good())
    throw Error("cannot open point-cloud file '" + path + "'");
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  pcl::PointCloud<pcl::PointXYZ> cloud;
  int rc = -1;
  if (ext == ".pcd") {
    cloud = loadPcdXyz(path, "point-cloud file");
    rc = 0;
  }
  else if (ext == ".ply")
    rc = pcl::io::loadPLYFile(path, cloud);
  else
    throw Error("point-cloud file '" + path + "': expected a .pcd or .ply file");
  if (rc < 0)
    throw Error("point-cloud file '" + path + "' could not be read (damaged, or not x y z points)");
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(cloud.size());
  for (const auto& p : cloud.points)
    pts.emplace_back(p.x, p.y, p.z);
  double scale = unit == LengthUnit::Millimetres ? 1e-3 : 1.0;
  if (unit == LengthUnit::Auto) {
    Eigen::AlignedBox3f b;
    for (const auto& p : pts)
      if (p.allFinite())
        b.extend(p);
    if (!b.isEmpty() && b.diagonal().norm() > 10.0) // as loadMesh: nothing we register is 10 m across
      scale = 1e-3;
  }
  return makePointCloudModel(pts, path, scale);
}

namespace {

// PCL's range images share static trigonometric lookup tables that the first constructor
// fills without a lock: fill them once, thread-safely, before any render.
void initRangeImageTables()
{
  static const bool done = [] {
    pcl::RangeImagePlanar warm;
    return true;
  }();
  (void)done;
}

} // namespace

CloudRenderer::CloudRenderer(const PointCloudModel& model, const Intrinsics& K, double near_plane)
    : model_(&model), K_(K), near_(near_plane)
{
  K_.validate();
  model.validate();
  if (!(near_plane > 0))
    throw Error("CloudRenderer: near plane must be positive");
  initRangeImageTables();
}

void ObjectRenderer::renderBox(const Pose& pose, const Box& box_in, DepthImage& depth, LabelImage* labels) const
{
  const Intrinsics& K = intrinsics();
  Box box = box_in.clipped(K.width, K.height);
  if (box.empty())
    box = Box{0, 0, 0, 0};
  thread_local DepthImage full_depth;
  thread_local LabelImage full_labels;
  render(pose, full_depth, labels ? &full_labels : nullptr);
  depth = DepthImage(box.width, box.height, 0.f);
  if (labels)
    *labels = LabelImage(box.width, box.height, 0);
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      depth(x, y) = full_depth(box.x + x, box.y + y);
      if (labels)
        (*labels)(x, y) = full_labels(box.x + x, box.y + y);
    }
}

void CloudRenderer::render(const Pose& pose, DepthImage& depth, LabelImage* labels) const
{
  depth = DepthImage(K_.width, K_.height, 0.f);
  if (labels)
    *labels = LabelImage(K_.width, K_.height, 0);
  const PointCloudModel& m = *model_;
  const Eigen::Affine3f T = pose.cast<float>();

  // The window the object can cover: the projected corners of its bounding box, grown by
  // the largest splat. With a corner behind the near plane, the whole image.
  const Eigen::AlignedBox3f b = m.bounds();
  double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300, zmin = 1e300;
  bool all_in_front = true;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3f q = T * b.corner(Eigen::AlignedBox3f::CornerType(c));
    if (!(q.z() > near_)) {
      all_in_front = false;
      break;
    }
    const Eigen::Vector2d uv = K_.project(q.cast<double>());
    u0 = std::min(u0, uv.x());
    u1 = std::max(u1, uv.x());
    v0 = std::min(v0, uv.y());
    v1 = std::max(v1, uv.y());
    zmin = std::min(zmin, double(q.z()));
  }
  int x0 = 0, y0 = 0, x1 = K_.width - 1, y1 = K_.height - 1;
  if (all_in_front) {
    const double pad = std::min(kSplatRadius * m.spacing * std::max(K_.fx, K_.fy) / zmin + 2, 1e5);
    u0 = std::max(u0, -1e6);
    v0 = std::max(v0, -1e6);
    u1 = std::min(u1, 1e6);
    v1 = std::min(v1, 1e6);
    if (u1 + pad < 0 || v1 + pad < 0 || u0 - pad > K_.width || v0 - pad > K_.height)
      return; // entirely outside the image
    x0 = std::max(0, int(std::floor(u0 - K_.pixel_center - pad)));
    y0 = std::max(0, int(std::floor(v0 - K_.pixel_center - pad)));
    x1 = std::min(K_.width - 1, int(std::ceil(u1 - K_.pixel_center + pad)));
    y1 = std::min(K_.height - 1, int(std::ceil(v1 - K_.pixel_center + pad)));
    if (x1 < x0 || y1 < y0)
      return;
  }
  const int w = x1 - x0 + 1, h = y1 - y0 + 1;

  // Nearest point per pixel: pcl::RangeImagePlanar's z-buffer. PCL samples pixel x at the
  // real coordinate x, so the principal point is shifted by pixel_center (as in
  // depthToRangeImagePlanar) and by the window's origin. Its sensor pose is the camera in
  // the model frame, so it takes the model's points as they are.
  pcl::PointCloud<pcl::PointXYZ> cloud;
  cloud.reserve(m.points.size());
  for (const auto& p : m.points)
    cloud.push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  const float cx = float(K_.cx - K_.pixel_center - x0), cy = float(K_.cy - K_.pixel_center - y0);
  pcl::RangeImagePlanar ri;
  ri.createFromPointCloudWithFixedSize(cloud, w, h, cx, cy, float(K_.fx), float(K_.fy), T.inverse(),
                                       pcl::RangeImage::CAMERA_FRAME, 0.f, float(near_));

  // Window z-buffer (depth along the axis, 0 = no point).
  std::vector<float> zbuf(std::size_t(w) * h, 0.f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float r = ri.points[std::size_t(y) * w + x].range;
      if (!std::isfinite(r) || r <= 0)
        continue;
      const double dx = (x - cx) / K_.fx, dy = (y - cy) / K_.fy;
      const float z = float(r / std::sqrt(dx * dx + dy * dy + 1.0));
      if (z >= near_)
        zbuf[std::size_t(y) * w + x] = z;
    }

  // Surface splatting (after Zwicker et al. 2001) on the z-buffered points. Each point is a
  // disc of radius rho = kSplatRadius * spacing; its pixel only says where it is to half a
  // pixel, so the disc is drawn half a pixel wider. Pass 1: the nearest disc per pixel
  // (the visible surface). Pass 2: every disc within `tol` of that surface is blended with
  // weights falling off to the disc's edge, so a slanted surface gets interpolated depth
  // instead of steps; discs farther back (the far side of the object seen through the gaps
  // between near points) are hidden. tol = 3 disc radii: the depth change across a disc of
  // a surface slanted up to ~55 degrees; surfaces seen at steeper, grazing angles come out
  // nearer than they are (by up to ~1 cm at 0.8 m, doc/cloud_models.md).
  const double rho = kSplatRadius * m.spacing;
  std::vector<float> nearest(zbuf.size(), 0.f);
  std::vector<float> acc_w(zbuf.size(), 0.f), acc_z(zbuf.size(), 0.f);
  auto forDisc = [&](int x, int y, float z, auto&& f) {
    // (Bounded so that a degenerate model cannot overflow the loop bounds.)
    const double rx = std::min(rho * K_.fx / z + 0.5, 4096.0), ry = std::min(rho * K_.fy / z + 0.5, 4096.0);
    const int ix = int(rx), iy = int(ry);
    for (int oy = -iy; oy <= iy; ++oy) {
      const int py = y + oy;
      if (py < 0 || py >= h)
        continue;
      for (int ox = -ix; ox <= ix; ++ox) {
        const int px = x + ox;
        if (px < 0 || px >= w)
          continue;
        const double d2 = double(ox) * ox / (rx * rx) + double(oy) * oy / (ry * ry);
        if (d2 <= 1.0)
          f(std::size_t(py) * w + px, d2);
      }
    }
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float z = zbuf[std::size_t(y) * w + x];
      if (z > 0)
        forDisc(x, y, z, [&](std::size_t i, double) {
          if (nearest[i] == 0.f || z < nearest[i])
            nearest[i] = z;
        });
    }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float z = zbuf[std::size_t(y) * w + x];
      if (!(z > 0))
        continue;
      const float tol = float(3.0 * (rho + 0.5 * z / K_.fx));
      forDisc(x, y, z, [&](std::size_t i, double d2) {
        if (z <= nearest[i] + tol) {
          const float wgt = float(1.0 - d2) + 0.05f; // the rim still counts a little
          acc_w[i] += wgt;
          acc_z[i] += wgt * z;
        }
      });
    }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = std::size_t(y) * w + x;
      if (!(nearest[i] > 0))
        continue;
      depth(x0 + x, y0 + y) = acc_w[i] > 0 ? acc_z[i] / acc_w[i] : nearest[i];
    }
  if (labels)
    for (std::size_t i = 0; i < depth.data.size(); ++i)
      labels->data[i] = depth.data[i] > 0 ? 1 : 0;
}

} // namespace hocp
