#include <hocp/render/synthetic.h>

#include <cmath>
#include <memory>
#include <random>

namespace hocp {

namespace {

Mesh placed(Mesh m, const Eigen::Vector3f& t, const Eigen::Matrix3f& R = Eigen::Matrix3f::Identity())
{
  Eigen::Affine3f T = Eigen::Affine3f::Identity();
  T.linear() = R;
  T.translation() = t;
  m.transform(T);
  return m;
}

// A triangular prism: the wedge that breaks the bracket's mirror symmetry.
Mesh makeWedge(float sx, float sy, float sz)
{
  Mesh m;
  m.name = "wedge";
  m.vertices = {{0, 0, 0}, {sx, 0, 0}, {0, 0, sz}, {0, sy, 0}, {sx, sy, 0}, {0, sy, sz}};
  m.triangles = {{0, 2, 1}, {3, 4, 5}, {0, 1, 4}, {0, 4, 3}, {0, 3, 5}, {0, 5, 2}, {1, 2, 5}, {1, 5, 4}};
  return m;
}

} // namespace

Mesh makeDemoObject()
{
  Mesh m;
  m.name = "demo_bracket";
  m.append(placed(makeBox({0.14f, 0.06f, 0.02f}), {0.0f, 0.0f, 0.01f}));   // base plate
  m.append(placed(makeBox({0.02f, 0.06f, 0.10f}), {-0.06f, 0.0f, 0.07f})); // upright
  m.append(placed(makeCylinder(0.018f, 0.05f), {0.04f, 0.0f, 0.045f}));    // knob
  m.append(placed(makeWedge(0.05f, 0.03f, 0.05f), {-0.05f, 0.0f, 0.02f})); // gusset, one side
  // Origin at the bounding-box centre, standing on z_min.
  const Eigen::Vector3f c = m.bounds().center();
  m.transform(Eigen::Affine3f(Eigen::Translation3f(-c)));
  return m;
}

std::unique_ptr<ClutteredScene> makeClutteredScene(const Mesh& object, const ClutteredSceneOptions& o)
{
  auto scene = std::make_unique<ClutteredScene>();
  ClutteredScene& s = *scene;
  s.K = Intrinsics::linemod();
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);

  // World frame: table plane z = 0, the object stands at the origin with a random yaw.
  const float zmin = object.bounds().min().z();
  Pose world_from_object = Pose::Identity();
  world_from_object.linear() = Eigen::AngleAxisd(2 * M_PI * uni(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  world_from_object.translation() = Eigen::Vector3d(0, 0, -zmin);

  // Camera: looking at the object centre from the given elevation, a random azimuth.
  const double el = o.camera_elevation_deg * M_PI / 180, az = 2 * M_PI * uni(rng);
  const Eigen::Vector3d target(0, 0, -zmin);
  const Eigen::Vector3d dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  Pose camera_from_world = lookAtPose(dir, o.camera_distance, 0.0, target);
  s.object_pose = camera_from_world * world_from_object;

  s.meshes.reserve(2 + std::size_t(o.distractors) + 1);
  s.meshes.push_back(object);
  std::vector<Pose> world_poses{world_from_object};
  if (o.table) {
    s.meshes.push_back(makePlane(3.0f, 3.0f));
    world_poses.push_back(Pose::Identity());
  }
  // Distractors on a ring around the object, never intersecting it.
  const double r_obj = 0.5 * object.bounds().diagonal().head<2>().norm();
  const int n_total = o.distractors + (o.occluder ? 1 : 0);
  for (int k = 0; k < n_total; ++k) {
    const bool occ = o.occluder && k == 0;
    const double size = 0.04 + 0.06 * uni(rng);
    double ang, rad;
    Mesh m;
    if (occ) {
      // Between the camera and the object, tall enough to hide a lower part of it.
      ang = az + (uni(rng) - 0.5) * 0.4;
      rad = r_obj + o.occluder_gap;
      const double obj_h = object.bounds().sizes().z();
      const double h = rad * std::tan(el) + (o.occluder_height - 0.15 + 0.3 * uni(rng)) * obj_h;
      const double drawn_width = 0.06 + 0.04 * uni(rng); // drawn either way: the same seed, the same scene
      m = makeBox({0.03f, float(o.occluder_width > 0 ? o.occluder_width : drawn_width), float(h)});
    }
    else {
      ang = 2 * M_PI * uni(rng);
      rad = r_obj + size + 0.03 + 0.15 * uni(rng);
      const int kind = int(uni(rng) * 3);
      m = kind == 0   ? makeBox({float(size), float(size * (0.6 + uni(rng))), float(size * 1.5)})
          : kind == 1 ? makeCylinder(float(size / 2), float(size * 1.5))
                      : makeUVSphere(float(size / 2), 16, 32);
    }
    const double h = m.bounds().sizes().z();
    Pose p = Pose::Identity();
    // Occluder faces the camera (its thin side along the line of sight).
    const double yaw = occ ? ang : 2 * M_PI * uni(rng);
    p.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    p.translation() = Eigen::Vector3d(rad * std::cos(ang), rad * std::sin(ang), h / 2 - m.bounds().center().z());
    m.name = "distractor";
    s.meshes.push_back(std::move(m));
    world_poses.push_back(p);
  }
  for (std::size_t k = 0; k < s.meshes.size(); ++k)
    s.items.push_back(RenderItem{&s.meshes[k], camera_from_world * world_poses[k], std::uint16_t(k + 1)});

  const DepthRenderer renderer(s.K);
  renderer.render(s.items, s.depth, &s.labels);
  DepthImage alone;
  LabelImage alone_labels;
  renderer.render({s.items[0]}, alone, &alone_labels);
  s.object_box = labelBox(alone_labels, 1);
  int all = 0, visible = 0;
  for (std::size_t i = 0; i < alone.data.size(); ++i) {
    all += alone_labels.data[i] == 1;
    visible += s.labels.data[i] == 1;
  }
  s.visible_fraction = all ? double(visible) / all : 0.0;
  return scene;
}

} // namespace hocp
