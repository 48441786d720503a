#include <hocp/render/view_sphere.h>

#include <cmath>
#include <map>

namespace hocp {

std::vector<Eigen::Vector3d> icosphereDirections(int level)
{
  if (level < 0 || level > 5)
    throw Error("icosphere level must be 0..5, got " + std::to_string(level));
  const double p = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, p, 0},  {1, p, 0},  {-1, -p, 0}, {1, -p, 0}, {0, -1, p},  {0, 1, p},
                                    {0, -1, -p}, {0, 1, -p}, {p, 0, -1},  {p, 0, 1},  {-p, 0, -1}, {-p, 0, 1}};
  for (auto& x : v)
    x.normalize();
  std::vector<Eigen::Vector3i> f = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end())
        return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = int(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> nf;
    nf.reserve(f.size() * 4);
    for (const auto& t : f) {
      const int a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), c = midpoint(t[2], t[0]);
      nf.emplace_back(t[0], a, c);
      nf.emplace_back(t[1], b, a);
      nf.emplace_back(t[2], c, b);
      nf.emplace_back(a, b, c);
    }
    f.swap(nf);
  }
  return v;
}

Pose lookAtPose(const Eigen::Vector3d& direction, double radius, double roll_deg, const Eigen::Vector3d& centre)
{
  const Eigen::Vector3d d = direction.normalized();
  const Eigen::Vector3d eye = centre + radius * d;
  const Eigen::Vector3d z = -d; // optical axis towards the centre
  // Image "down" (+y) should point along the model's -z; at the poles use +y instead.
  Eigen::Vector3d up(0, 0, 1);
  if (std::abs(z.dot(up)) > 0.999)
    up = Eigen::Vector3d(0, 1, 0);
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R_cam_to_model;
  R_cam_to_model << x, y, z;
  const Eigen::Matrix3d roll = Eigen::AngleAxisd(roll_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Pose T = Pose::Identity();
  T.linear() = roll * R_cam_to_model.transpose();
  T.translation() = -T.linear() * eye;
  return T;
}

std::vector<ViewPose> sampleViewSphere(const ViewSphereOptions& o)
{
  if (o.radii.empty() || o.rolls_deg.empty())
    throw Error("view sphere: radii and rolls must not be empty");
  for (double r : o.radii)
    if (!(r > 0))
      throw Error("view sphere: radii must be positive");
  std::vector<ViewPose> views;
  const auto dirs = icosphereDirections(o.level);
  for (std::size_t k = 0; k < dirs.size(); ++k) {
    const double elev = std::asin(std::clamp(dirs[k].z(), -1.0, 1.0)) * 180.0 / M_PI;
    if (elev < o.min_elevation_deg - 1e-9 || elev > o.max_elevation_deg + 1e-9)
      continue;
    for (double r : o.radii)
      for (double roll : o.rolls_deg) {
        ViewPose v;
        v.object_to_camera = lookAtPose(dirs[k], r, roll, o.centre);
        v.direction = dirs[k];
        v.roll_deg = roll;
        v.radius = r;
        v.direction_index = int(k);
        views.push_back(v);
      }
  }
  return views;
}

} // namespace hocp
