#include <hocp/render/scene.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

namespace hocp {

namespace {

/// Sequential splitmix64: portable, so distractor layouts are identical everywhere.
class Rng {
public:
  explicit Rng(std::uint64_t seed) : state_(seed * 0x2545f4914f6cdd1dull + 0x632be59bd9b4e019ull) {}
  std::uint64_t next()
  {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  int index(int n) { return int(next() % std::uint64_t(n)); }

private:
  std::uint64_t state_;
};

double median(std::vector<double> v)
{
  if (v.empty())
    return 0;
  const std::size_t n = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + n, v.end());
  double m = v[n];
  if (v.size() % 2 == 0)
    m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + n));
  return m;
}

/// Oriented box: centre, axes (columns of R), half extents.
struct Obb {
  Eigen::Vector3d c;
  Eigen::Matrix3d R;
  Eigen::Vector3d h;
};

Obb meshObb(const Mesh& mesh, const Pose& pose)
{
  const Eigen::AlignedBox3f b = mesh.bounds();
  return {pose * b.center().cast<double>(), pose.linear(), 0.5 * b.sizes().cast<double>()};
}

/// Separating-axis test for two oriented boxes.
bool obbIntersect(const Obb& a, const Obb& b)
{
  const Eigen::Matrix3d R = a.R.transpose() * b.R;
  const Eigen::Vector3d t = a.R.transpose() * (b.c - a.c);
  Eigen::Matrix3d AR = R.cwiseAbs().array() + 1e-9;
  for (int i = 0; i < 3; ++i)
    if (std::abs(t[i]) > a.h[i] + b.h.dot(AR.row(i)))
      return false;
  for (int j = 0; j < 3; ++j)
    if (std::abs(t.dot(R.col(j))) > a.h.dot(AR.col(j)) + b.h[j])
      return false;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = a.h[i1] * AR(i2, j) + a.h[i2] * AR(i1, j);
      const double rb = b.h[j1] * AR(i, j2) + b.h[j2] * AR(i, j1);
      if (std::abs(t[i2] * R(i1, j) - t[i1] * R(i2, j)) > ra + rb)
        return false;
    }
  return true;
}

double pointObbDistance(const Eigen::Vector3d& p, const Obb& b)
{
  const Eigen::Vector3d q = b.R.transpose() * (p - b.c);
  const Eigen::Vector3d d = (q.cwiseAbs() - b.h).cwiseMax(0.0);
  return d.norm();
}

Obb grown(Obb b, double margin)
{
  b.h.array() += margin;
  return b;
}

Obb distractorObb(const Distractor& d)
{
  Eigen::Vector3d h;
  switch (d.shape) {
  case DistractorShape::Box:
    h = 0.5 * d.dims;
    break;
  case DistractorShape::Cylinder:
    h = {d.dims[0], d.dims[0], 0.5 * d.dims[2]};
    break;
  case DistractorShape::Sphere:
    h = Eigen::Vector3d::Constant(d.dims[0]);
    break;
  }
  return {d.pose.translation(), d.pose.linear(), h};
}

/// A rotation whose third column is n.
Eigen::Matrix3d frameWithZ(const Eigen::Vector3d& n, const Eigen::Vector3d& hint_x)
{
  Eigen::Vector3d x = hint_x - n * n.dot(hint_x);
  if (x.norm() < 1e-6)
    x = n.unitOrthogonal();
  x.normalize();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = n.cross(x);
  R.col(2) = n;
  return R;
}

} // namespace

TablePlane fitTablePlane(const std::vector<SceneObject>& objects, const TableFitOptions& o)
{
  if (objects.empty())
    throw Error("fitTablePlane: no objects");
  if (o.up_axis < 0 || o.up_axis > 2)
    throw Error("fitTablePlane: up_axis must be 0, 1 or 2");
  const std::size_t n = objects.size();
  std::vector<Eigen::Vector3d> axes(n);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (!objects[i].mesh || objects[i].mesh->vertices.empty())
      throw Error("fitTablePlane: object " + std::to_string(objects[i].obj_id) + " has no mesh");
    axes[i] = objects[i].pose.linear().col(o.up_axis).normalized();
    centroid += objects[i].pose.translation();
  }
  centroid /= double(n);

  TablePlane plane;
  plane.axis_inlier.assign(n, true);
  // Start from the axis with the smallest summed angle to the others (a robust seed),
  // then two rounds of mean-of-inliers.
  Eigen::Vector3d normal = axes[0];
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    double s = 0;
    for (std::size_t j = 0; j < n; ++j)
      s += std::acos(std::clamp(axes[i].dot(axes[j]), -1.0, 1.0));
    if (s < best) {
      best = s;
      normal = axes[i];
    }
  }
  const double cos_max = std::cos(o.max_axis_deviation_deg * M_PI / 180.0);
  for (int round = 0; round < 3; ++round) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      plane.axis_inlier[i] = axes[i].dot(normal) >= cos_max;
      if (plane.axis_inlier[i])
        sum += axes[i];
    }
    if (sum.norm() < 1e-9)
      break;
    normal = sum.normalized();
  }
  if (normal.dot(centroid) > 0) // the camera (origin) is above the table
    normal = -normal;
  const Eigen::Vector3d axis_normal = normal;

  // Lowest point of each object along the normal (3D point and its height).
  std::vector<double> low(n);
  std::vector<Eigen::Vector3d> low_pt(n);
  auto lowest = [&](const Eigen::Vector3d& nrm) {
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Matrix3d R = objects[i].pose.linear();
      const Eigen::Vector3d t = objects[i].pose.translation();
      const Eigen::Vector3d nm = R.transpose() * nrm; // normal in the model frame
      double m = std::numeric_limits<double>::infinity();
      Eigen::Vector3d arg = Eigen::Vector3d::Zero();
      for (const auto& v : objects[i].mesh->vertices) {
        const double h = nm.dot(v.cast<double>());
        if (h < m) {
          m = h;
          arg = v.cast<double>();
        }
      }
      low[i] = m + nrm.dot(t);
      low_pt[i] = R * arg + t;
    }
  };
  // Height inliers: up axis not an outlier (a leaning object's corner is no support
  // point) and lowest point within the robust band around the median.
  auto classify = [&]() {
    std::vector<double> cand;
    for (std::size_t i = 0; i < n; ++i)
      if (plane.axis_inlier[i])
        cand.push_back(low[i]);
    if (cand.empty())
      cand = low;
    const double med = median(cand);
    std::vector<double> dev;
    for (double h : cand)
      dev.push_back(std::abs(h - med));
    const double tol = std::clamp(3.0 * 1.4826 * median(dev), o.min_height_tolerance, o.max_height_tolerance);
    plane.height_inlier.assign(n, false);
    int count = 0;
    for (std::size_t i = 0; i < n; ++i)
      if ((plane.axis_inlier[i] || cand.size() == n) && std::abs(low[i] - med) <= tol) {
        plane.height_inlier[i] = true;
        ++count;
      }
    if (count == 0) // cannot happen with a median, but stay safe
      plane.height_inlier.assign(n, true);
  };
  // Refine the normal by a least-squares plane through the inliers' lowest points, as long
  // as they span an area (not collinear) and the result stays near the axes' mean.
  const double cos_refine = std::cos(o.max_refine_deg * M_PI / 180.0);
  for (int round = 0; round < 3; ++round) {
    lowest(normal);
    classify();
    if (o.max_refine_deg <= 0)
      break;
    std::vector<Eigen::Vector3d> pts;
    for (std::size_t i = 0; i < n; ++i)
      if (plane.height_inlier[i])
        pts.push_back(low_pt[i]);
    if (pts.size() < 4)
      break;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : pts)
      mean += p;
    mean /= double(pts.size());
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const auto& p : pts)
      C += (p - mean) * (p - mean).transpose();
    C /= double(pts.size());
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    if (es.eigenvalues()[1] < o.min_spread * o.min_spread)
      break; // nearly collinear support points: keep the axes' normal
    Eigen::Vector3d fit = es.eigenvectors().col(0);
    if (fit.dot(axis_normal) < 0)
      fit = -fit;
    if (fit.dot(axis_normal) < cos_refine)
      break;
    normal = fit;
  }
  lowest(normal);
  classify();
  plane.normal = normal;
  std::vector<double> inl;
  for (std::size_t i = 0; i < n; ++i)
    if (plane.height_inlier[i])
      inl.push_back(low[i]);
  std::sort(inl.begin(), inl.end());
  const double q = std::clamp(o.height_quantile, 0.0, 1.0);
  const double pos = q * double(inl.size() - 1);
  const std::size_t k = std::size_t(std::floor(pos));
  const double frac = pos - double(k);
  plane.offset = k + 1 < inl.size() ? inl[k] * (1 - frac) + inl[k + 1] * frac : inl[k];
  plane.gaps.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    plane.gaps[i] = low[i] - plane.offset;
  plane.centre = centroid - normal * plane.height(centroid);
  return plane;
}

Mesh makeTableMesh(const TablePlane& plane, double size)
{
  Mesh m = makePlane(float(size), float(size));
  Eigen::Affine3f T = Eigen::Affine3f::Identity();
  T.linear() = frameWithZ(plane.normal, Eigen::Vector3d::UnitX()).cast<float>();
  T.translation() = plane.centre.cast<float>();
  m.transform(T);
  m.name = "table";
  return m;
}

bool distractorContains(const Distractor& d, const Eigen::Vector3d& p)
{
  const Eigen::Vector3d q = d.pose.inverse() * p;
  switch (d.shape) {
  case DistractorShape::Box:
    return (q.cwiseAbs() - 0.5 * d.dims).maxCoeff() <= 0;
  case DistractorShape::Cylinder:
    return q.head<2>().norm() <= d.dims[0] && std::abs(q.z()) <= 0.5 * d.dims[2];
  case DistractorShape::Sphere:
    return q.norm() <= d.dims[0];
  }
  return false;
}

std::vector<Distractor> placeDistractors(const std::vector<SceneObject>& objects, const TablePlane& table,
                                         const Intrinsics& K, const DistractorOptions& o)
{
  std::vector<Distractor> out;
  if (o.count <= 0)
    return out;
  if (!(o.min_size > 0 && o.min_size <= o.max_size))
    throw Error("placeDistractors: need 0 < min_size <= max_size");
  const Eigen::Vector3d n = table.normal;
  // Plane axes: "away" is the optical axis projected onto the table, "side" across it.
  const Eigen::Matrix3d F = frameWithZ(n, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d away = F.col(0), side = F.col(1);

  std::vector<Obb> blocked;
  double s0 = 0, s1 = 0, f0 = 0, f1 = 0;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    blocked.push_back(grown(meshObb(*objects[i].mesh, objects[i].pose), o.clearance));
    const Eigen::Vector3d c = objects[i].pose.translation() - table.centre;
    const double s = c.dot(side), f = c.dot(away);
    if (i == 0 || s < s0)
      s0 = s;
    if (i == 0 || s > s1)
      s1 = s;
    if (i == 0 || f < f0)
      f0 = f;
    if (i == 0 || f > f1)
      f1 = f;
  }
  s0 -= o.side_margin;
  s1 += o.side_margin;
  f1 += o.behind_margin;

  Rng rng(o.seed);
  for (int k = 0; k < o.count; ++k)
    for (int attempt = 0; attempt < o.max_attempts; ++attempt) {
      Distractor d;
      d.shape = DistractorShape(rng.index(3));
      double height = 0;
      switch (d.shape) {
      case DistractorShape::Box:
        d.dims = {rng.uniform(o.min_size, o.max_size), rng.uniform(o.min_size, o.max_size),
                  rng.uniform(o.min_size, o.max_size)};
        height = d.dims[2];
        break;
      case DistractorShape::Cylinder: {
        const double r = 0.5 * rng.uniform(o.min_size, o.max_size);
        d.dims = {r, r, rng.uniform(o.min_size, o.max_size)};
        height = d.dims[2];
        break;
      }
      case DistractorShape::Sphere: {
        const double r = 0.5 * rng.uniform(o.min_size, o.max_size);
        d.dims = {r, r, r};
        height = 2 * r;
        break;
      }
      }
      const double yaw = rng.uniform(0, 2 * M_PI);
      const double s = rng.uniform(s0, s1), f = rng.uniform(f0, f1);
      const Eigen::Vector3d foot = table.centre + s * side + f * away;
      d.pose = Pose::Identity();
      d.pose.linear() = F * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      d.pose.translation() = foot + n * (0.5 * height + 1e-4);
      const Eigen::Vector3d c = d.pose.translation();
      if (!(c.z() > 0.1))
        continue;
      const Eigen::Vector2d uv = K.project(c);
      if (!(uv.x() >= 0 && uv.y() >= 0 && uv.x() < K.width && uv.y() < K.height))
        continue;
      bool ok = true;
      if (d.shape == DistractorShape::Sphere) {
        for (const auto& b : blocked)
          if (pointObbDistance(c, b) <= d.dims[0]) {
            ok = false;
            break;
          }
      }
      else {
        const Obb me = distractorObb(d);
        for (const auto& b : blocked)
          if (obbIntersect(me, b)) {
            ok = false;
            break;
          }
      }
      if (!ok)
        continue;
      switch (d.shape) {
      case DistractorShape::Box:
        d.mesh = makeBox(d.dims.cast<float>());
        break;
      case DistractorShape::Cylinder:
        d.mesh = makeCylinder(float(d.dims[0]), float(d.dims[2]), 32);
        break;
      case DistractorShape::Sphere:
        d.mesh = makeUVSphere(float(d.dims[0]), 16, 32);
        break;
      }
      d.mesh.transform(d.pose.cast<float>());
      d.mesh.name = "distractor";
      blocked.push_back(grown(distractorObb(d), o.clearance));
      out.push_back(std::move(d));
      break;
    }
  return out;
}

std::vector<RenderItem> ComposedScene::items() const
{
  std::vector<RenderItem> items;
  for (std::size_t i = 0; i < objects.size(); ++i)
    items.push_back({objects[i].mesh, objects[i].pose, std::uint16_t(i + 1)});
  if (has_table)
    items.push_back({&table_mesh, Pose::Identity(), kTableLabel});
  for (const auto& d : distractors)
    items.push_back({&d.mesh, Pose::Identity(), kDistractorLabel});
  return items;
}

ComposedScene composeScene(const std::vector<SceneObject>& objects, const Intrinsics& K, const SceneOptions& options)
{
  ComposedScene scene;
  scene.objects = objects;
  if (objects.empty())
    return scene;
  const bool need_plane = options.table || options.distractors.count > 0;
  if (need_plane)
    scene.table = fitTablePlane(objects, options.table_fit);
  if (options.table) {
    scene.has_table = true;
    scene.table_mesh = makeTableMesh(scene.table, options.table_size);
  }
  scene.table_cutout_depth = options.table_cutout_depth;
  scene.distractors = placeDistractors(objects, scene.table, K, options.distractors);
  return scene;
}

ObjectRender renderObjectAlone(const Mesh& mesh, const Pose& pose, const Intrinsics& K)
{
  ObjectRender r;
  const double near = 0.05;
  double umin = std::numeric_limits<double>::infinity(), vmin = umin;
  double umax = -umin, vmax = -umin;
  bool behind = false;
  const Eigen::Matrix3d R = pose.linear();
  const Eigen::Vector3d t = pose.translation();
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d p = R * v.cast<double>() + t;
    if (p.z() < near) {
      behind = true;
      continue;
    }
    const Eigen::Vector2d uv = K.project(p);
    umin = std::min(umin, uv.x());
    umax = std::max(umax, uv.x());
    vmin = std::min(vmin, uv.y());
    vmax = std::max(vmax, uv.y());
  }
  if (!std::isfinite(umin))
    return r;
  const double pc = K.pixel_center;
  int i0 = -K.width, i1 = 2 * K.width - 1, j0 = -K.height, j1 = 2 * K.height - 1;
  if (!behind) {
    i0 = std::max(i0, int(std::floor(umin - pc)) - 1);
    i1 = std::min(i1, int(std::ceil(umax - pc)) + 1);
    j0 = std::max(j0, int(std::floor(vmin - pc)) - 1);
    j1 = std::min(j1, int(std::ceil(vmax - pc)) + 1);
  }
  if (i0 > i1 || j0 > j1)
    return r;
  Intrinsics Kc = K;
  Kc.cx = K.cx - i0;
  Kc.cy = K.cy - j0;
  Kc.width = i1 - i0 + 1;
  Kc.height = j1 - j0 + 1;
  r.depth = DepthRenderer(Kc, near).render(mesh, pose);
  r.offset_x = i0;
  r.offset_y = j0;
  return r;
}

InstanceStats computeInstanceStats(const ObjectRender& alone, const DepthImage& scene_depth, const Intrinsics& K,
                                   double delta)
{
  InstanceStats s;
  const int W = K.width, H = K.height;
  s.mask = Image<std::uint8_t>(W, H, 0);
  s.mask_visib = Image<std::uint8_t>(W, H, 0);
  if (scene_depth.width != W || scene_depth.height != H)
    throw Error("computeInstanceStats: scene depth size differs from the intrinsics");
  int ax0 = std::numeric_limits<int>::max(), ay0 = ax0, ax1 = std::numeric_limits<int>::min(), ay1 = ax1;
  int vx0 = ax0, vy0 = ax0, vx1 = ax1, vy1 = ax1;
  const double pc = K.pixel_center;
  for (int j = 0; j < alone.depth.height; ++j)
    for (int i = 0; i < alone.depth.width; ++i) {
      const float zo = alone.depth(i, j);
      if (!(zo > 0))
        continue;
      const int x = i + alone.offset_x, y = j + alone.offset_y;
      ++s.px_count_all;
      ax0 = std::min(ax0, x);
      ax1 = std::max(ax1, x);
      ay0 = std::min(ay0, y);
      ay1 = std::max(ay1, y);
      if (x < 0 || y < 0 || x >= W || y >= H)
        continue;
      s.mask(x, y) = 1;
      const float zs = scene_depth(x, y);
      if (zs > 0)
        ++s.px_count_valid;
      // Distances along the ray: both depths share the ray's length factor.
      const double rx = (x + pc - K.cx) / K.fx, ry = (y + pc - K.cy) / K.fy;
      const double f = std::sqrt(rx * rx + ry * ry + 1.0);
      const bool visible = !(zs > 0) || (double(zo) - double(zs)) * f <= delta;
      if (visible) {
        s.mask_visib(x, y) = 1;
        ++s.px_count_visib;
        vx0 = std::min(vx0, x);
        vx1 = std::max(vx1, x);
        vy0 = std::min(vy0, y);
        vy1 = std::max(vy1, y);
      }
    }
  s.visib_fract = s.px_count_all > 0 ? double(s.px_count_visib) / s.px_count_all : 0.0;
  if (s.px_count_visib > 0) {
    s.bbox_obj = Box{ax0, ay0, ax1 - ax0, ay1 - ay0};
    s.bbox_visib = Box{vx0, vy0, vx1 - vx0, vy1 - vy0};
  }
  return s;
}

RenderedFrame renderFrame(const ComposedScene& scene, const Intrinsics& K, const KinectV1Options* sensor,
                          double visib_delta)
{
  RenderedFrame f;
  DepthRenderer renderer(K);
  const std::vector<RenderItem> items = scene.items();
  renderer.render(items, f.clean, &f.labels);
  if (scene.has_table && scene.table_cutout_depth > 0 && !scene.objects.empty()) {
    // Where the table hides an object point that is at most table_cutout_depth below it,
    // show the object (see SceneOptions::table_cutout_depth).
    std::vector<RenderItem> no_table;
    for (const auto& it : items)
      if (it.label != ComposedScene::kTableLabel)
        no_table.push_back(it);
    DepthImage d2;
    LabelImage l2;
    renderer.render(no_table, d2, &l2);
    const std::uint16_t n = std::uint16_t(scene.objects.size());
    for (int y = 0; y < K.height; ++y)
      for (int x = 0; x < K.width; ++x) {
        const std::uint16_t l = l2(x, y);
        if (f.labels(x, y) != ComposedScene::kTableLabel || l == 0 || l > n)
          continue;
        const double h = scene.table.height(K.backproject(x, y, d2(x, y)));
        if (h >= -scene.table_cutout_depth) {
          f.clean(x, y) = d2(x, y);
          f.labels(x, y) = l;
        }
      }
  }
  f.depth = sensor ? applyKinectV1(f.clean, K, *sensor) : f.clean;
  for (const auto& o : scene.objects) {
    if (!o.mesh)
      throw Error("renderFrame: object " + std::to_string(o.obj_id) + " has no mesh");
    f.instances.push_back(computeInstanceStats(renderObjectAlone(*o.mesh, o.pose, K), f.depth, K, visib_delta));
  }
  return f;
}

} // namespace hocp
