#include <hocp/registration/cluttered_views.h>

#include <hocp/render/sensor_model.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace hocp {

namespace {

// A thin box in front of the object covering the silhouette pixels beyond a line of
// random direction, placed so that `hide` of them are covered.
bool addOccluder(const LabelImage& object_labels, const DepthImage& object_depth, const Intrinsics& K, double hide,
                 std::mt19937_64& rng, std::vector<Mesh>& meshes, std::vector<Pose>& poses)
{
  std::vector<Eigen::Vector2d> sil;
  float z_near = 1e9f;
  for (int y = 0; y < object_labels.height; ++y)
    for (int x = 0; x < object_labels.width; ++x)
      if (object_labels(x, y) == kObject) {
        sil.emplace_back(x + K.pixel_center, y + K.pixel_center);
        z_near = std::min(z_near, object_depth(x, y));
      }
  if (sil.size() < 20 || hide <= 0)
    return false;
  const double angle = std::uniform_real_distribution<double>(0, 2 * M_PI)(rng);
  const Eigen::Vector2d u(std::cos(angle), std::sin(angle)), v(-u.y(), u.x());
  std::vector<double> along(sil.size());
  double v_lo = 1e18, v_hi = -1e18;
  for (std::size_t i = 0; i < sil.size(); ++i) {
    along[i] = u.dot(sil[i]);
    v_lo = std::min(v_lo, v.dot(sil[i]));
    v_hi = std::max(v_hi, v.dot(sil[i]));
  }
  std::vector<double> sorted = along;
  const std::size_t k = std::min(sorted.size() - 1, std::size_t((1.0 - hide) * double(sorted.size())));
  std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
  const double cut = sorted[k];
  const double far_end = *std::max_element(along.begin(), along.end());
  // The front face between 3 and 25 cm in front of the object (never nearer than 0.45 m).
  const double z = std::max(0.45, double(z_near) - std::uniform_real_distribution<double>(0.03, 0.25)(rng));
  const double metres_per_px = z / K.fx;
  const double margin_px = 30;
  const double length = (far_end - cut + margin_px) * metres_per_px;
  const double width = (v_hi - v_lo + 2 * margin_px) * metres_per_px;
  const double thickness = std::uniform_real_distribution<double>(0.02, 0.08)(rng);
  // The box's near edge lies on the cut line, its body beyond it along u.
  const double v_mid = 0.5 * (v_lo + v_hi);
  const Eigen::Vector2d edge_px = cut * u + v_mid * v;
  const Eigen::Vector3d edge = K.backproject(edge_px.x() - K.pixel_center, edge_px.y() - K.pixel_center, z);
  Pose pose = Pose::Identity();
  pose.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = edge + 0.5 * length * Eigen::Vector3d(u.x(), u.y(), 0) + Eigen::Vector3d(0, 0, 0.5 * thickness);
  meshes.push_back(makeBox(Eigen::Vector3f(float(length), float(width), float(thickness))));
  poses.push_back(pose);
  return true;
}

// One of the other objects in front of this one, turned at random, its centre projected
// off the silhouette's centre by a random share of the silhouette's radius; moved outwards
// until it hides at most about max_hidden.
bool addMeshOccluder(const std::vector<Mesh>& meshes_in, const LabelImage& object_labels,
                     const DepthImage& object_depth, const Intrinsics& K, double max_hidden, std::mt19937_64& rng,
                     std::vector<Mesh>& meshes, std::vector<Pose>& poses)
{
  if (meshes_in.empty())
    return false;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  std::size_t n = 0;
  float z_near = 1e9f;
  for (int y = 0; y < object_labels.height; ++y)
    for (int x = 0; x < object_labels.width; ++x)
      if (object_labels(x, y) == kObject) {
        mean += Eigen::Vector2d(x + K.pixel_center, y + K.pixel_center);
        z_near = std::min(z_near, object_depth(x, y));
        ++n;
      }
  if (n < 20)
    return false;
  mean /= double(n);
  const double radius_px = std::sqrt(double(n) / M_PI);
  const Mesh& mesh = meshes_in[rng() % meshes_in.size()];
  if (mesh.triangles.empty())
    return false;
  std::uniform_real_distribution<double> unit(0, 1);
  // A random rotation from three uniform numbers (Shoemake), so that it follows the seed.
  const double u1 = unit(rng), u2 = 2 * M_PI * unit(rng), u3 = 2 * M_PI * unit(rng);
  const Eigen::Quaterniond q(std::sqrt(u1) * std::cos(u3), std::sqrt(1 - u1) * std::sin(u2),
                             std::sqrt(1 - u1) * std::cos(u2), std::sqrt(u1) * std::sin(u3));
  const Eigen::Vector3d centre = mesh.bounds().center().cast<double>();
  const double half_depth = 0.5 * double(mesh.diameter());
  const double z = std::max(0.45 + half_depth,
                            double(z_near) - half_depth - std::uniform_real_distribution<double>(0.01, 0.15)(rng));
  const double angle = 2 * M_PI * unit(rng);
  const Eigen::Vector2d dir(std::cos(angle), std::sin(angle));
  DepthRenderer renderer(K);
  std::size_t object_px = n;
  for (double shift = unit(rng); shift < 3.0; shift += 0.25) {
    const Eigen::Vector2d at = mean + shift * radius_px * dir;
    Pose pose = Pose::Identity();
    pose.linear() = q.normalized().toRotationMatrix();
    pose.translation() = K.backproject(at.x() - K.pixel_center, at.y() - K.pixel_center, z) - pose.linear() * centre;
    // How much of the silhouette it hides there.
    const DepthImage d = renderer.render(mesh, pose);
    std::size_t hidden = 0;
    for (std::size_t i = 0; i < d.data.size(); ++i)
      hidden += object_labels.data[i] == kObject && d.data[i] > 0 && d.data[i] < object_depth.data[i];
    if (double(hidden) <= (max_hidden + 0.05) * double(object_px)) {
      meshes.push_back(mesh);
      poses.push_back(pose);
      return true;
    }
  }
  return false;
}

// A coarse box as the benchmark makes one: the silhouette's box, 10% wider per side,
// shifted by up to 5% of its size.
Box coarseBoxAbout(const Box& b, std::mt19937_64& rng, int width, int height)
{
  std::uniform_real_distribution<double> shift(-0.05, 0.05);
  Box c;
  c.x = int(std::lround(b.x - 0.1 * b.width + shift(rng) * b.width));
  c.y = int(std::lround(b.y - 0.1 * b.height + shift(rng) * b.height));
  c.width = int(std::lround(1.2 * b.width));
  c.height = int(std::lround(1.2 * b.height));
  return c.clipped(width, height);
}

} // namespace

bool renderClutteredView(const ObjectRenderer& object, const Pose& T, const Intrinsics& K, const ClutterSpec& spec,
                         std::uint64_t seed, ClutteredView& out)
{
  std::mt19937_64 rng(seed);
  DepthImage object_depth;
  LabelImage object_labels;
  object.render(T, object_depth, &object_labels);
  // The object's renderer has a camera of its own: it must be K's, pixel for pixel.
  if (object_depth.width != K.width || object_depth.height != K.height || object_labels.width != K.width ||
      object_labels.height != K.height)
    throw Error("renderClutteredView: the object's renderer draws " + std::to_string(object_depth.width) + "x" +
                std::to_string(object_depth.height) + " images but the camera is " + std::to_string(K.width) + "x" +
                std::to_string(K.height));
  const Box silhouette = labelBox(object_labels, kObject);
  if (silhouette.empty())
    return false;

  std::vector<Mesh> meshes;
  std::vector<Pose> poses;
  // The table, when the camera is above it (views from below the horizon have none).
  const Eigen::Vector3d camera_in_model = T.inverse().translation();
  if (camera_in_model.z() > spec.floor_z + 0.01) {
    Pose table = T;
    table.translate(Eigen::Vector3d(spec.centre.x(), spec.centre.y(), spec.floor_z));
    meshes.push_back(makePlane(2.f, 2.f));
    poses.push_back(table);
    // Up to two solids standing beside the object.
    std::uniform_real_distribution<double> unit(0, 1);
    const int solids = int(rng() % 3);
    for (int s = 0; s < solids; ++s) {
      const double size = spec.diameter * (0.3 + 0.7 * unit(rng));
      const double r = spec.diameter * (0.6 + 0.9 * unit(rng)) + 0.5 * size;
      const double a = 2 * M_PI * unit(rng), yaw = 2 * M_PI * unit(rng);
      Pose p = T;
      p.translate(Eigen::Vector3d(spec.centre.x() + r * std::cos(a), spec.centre.y() + r * std::sin(a),
                                  spec.floor_z + 0.5 * size));
      p.rotate(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
      meshes.push_back(makeBox(Eigen::Vector3f(float(size), float(size * (0.5 + unit(rng))), float(size))));
      poses.push_back(p);
    }
  }
  const double hide = std::uniform_real_distribution<double>(0, spec.max_hidden)(rng);
  const bool other_object = spec.occluder_meshes && !spec.occluder_meshes->empty() && rng() % 2 == 0;
  out.occluder.clear();
  if (other_object &&
      addMeshOccluder(*spec.occluder_meshes, object_labels, object_depth, K, spec.max_hidden, rng, meshes, poses))
    out.occluder = meshes.back().name;
  else if (addOccluder(object_labels, object_depth, K, hide, rng, meshes, poses))
    out.occluder = "box";

  std::vector<RenderItem> items;
  for (std::size_t i = 0; i < meshes.size(); ++i)
    items.push_back({&meshes[i], poses[i], kClutter});
  DepthImage clutter_depth;
  LabelImage clutter_labels;
  DepthRenderer(K).render(items, clutter_depth, &clutter_labels);

  // The nearer surface wins, pixel by pixel (the object may be drawn by any renderer).
  DepthImage clean(K.width, K.height, 0.f);
  out.labels = LabelImage(K.width, K.height, kNothing);
  std::size_t seen = 0, full = 0;
  for (std::size_t i = 0; i < clean.data.size(); ++i) {
    const float zo = object_depth.data[i], zc = clutter_depth.data[i];
    const bool object_here = zo > 0 && (!(zc > 0) || zo <= zc);
    full += zo > 0;
    if (object_here) {
      clean.data[i] = zo;
      out.labels.data[i] = kObject;
      ++seen;
    }
    else if (zc > 0) {
      clean.data[i] = zc;
      out.labels.data[i] = kClutter;
    }
  }
  out.hidden = full ? 1.0 - double(seen) / double(full) : 1.0;
  KinectV1Options sensor;
  sensor.seed = seed;
  out.depth = applyKinectV1(clean, K, sensor);
  out.box = coarseBoxAbout(silhouette, rng, K.width, K.height);
  return !out.box.empty() && seen > 0;
}

} // namespace hocp
