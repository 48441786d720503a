#include "baselines.h"

#include <hocp/eval/method.h>
#include <hocp/core/stopwatch.h>
#include <hocp/refine/surface_samples.h>

#include <pcl/common/centroid.h>
#include <pcl/features/normal_3d.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <random>

namespace hocp::eval {

std::string boxMarginProblem(double margin)
{
  if (margin == -1 || (margin >= 0 && margin <= 10))
    return {};
  return "expected -1 (nothing) or a fraction in [0, 10], got " + std::to_string(margin);
}

ObjectModel makeObjectModel(int obj_id, Mesh mesh, double diameter, bool symmetric, int num_samples, unsigned seed)
{
  if (mesh.triangles.empty())
    throw Error("makeObjectModel: object " + std::to_string(obj_id) + " has an empty mesh");
  if (!(diameter > 0))
    throw Error("makeObjectModel: object " + std::to_string(obj_id) + " has a non-positive diameter");
  ObjectModel m;
  m.obj_id = obj_id;
  m.diameter = diameter;
  m.symmetric = symmetric;
  SurfaceSamples samples;
  try {
    samples = sampleSurface(mesh, num_samples, seed);
  }
  catch (const Error& e) {
    throw Error("makeObjectModel: object " + std::to_string(obj_id) + ": " + e.what());
  }
  m.cloud = std::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  m.cloud->reserve(samples.points.size());
  for (std::size_t i = 0; i < samples.points.size(); ++i) {
    pcl::PointNormal q;
    q.getVector3fMap() = samples.points[i];
    q.getNormalVector3fMap() = samples.normals[i];
    q.curvature = 0;
    m.cloud->push_back(q);
  }
  m.cloud->is_dense = true;
  m.mesh = std::move(mesh);
  return m;
}

ObjectModel makeObjectModel(int obj_id, const PointCloudModel& cloud, bool symmetric, const Eigen::Vector3f* viewpoint)
{
  const std::string name = "point-cloud model '" + cloud.name + "'";
  ObjectModel m;
  m.obj_id = obj_id;
  m.symmetric = symmetric;
  m.diameter = cloud.diameter();
  if (!(m.diameter > 0))
    throw Error(name + ": every point is the same point");
  m.mesh.vertices = cloud.points;
  m.mesh.name = cloud.name;
  auto xyz = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  for (const auto& v : cloud.points)
    xyz->push_back(pcl::PointXYZ(v.x(), v.y(), v.z()));
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(xyz);
  ne.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
  ne.setRadiusSearch(0.05 * m.diameter);
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  Eigen::Vector4f centroid;
  pcl::compute3DCentroid(*xyz, centroid);
  m.cloud = std::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  for (std::size_t i = 0; i < xyz->size(); ++i) {
    Eigen::Vector3f n = normals[i].getNormalVector3fMap();
    if (!n.allFinite())
      continue;
    const Eigen::Vector3f p = (*xyz)[i].getVector3fMap();
    const bool flip = viewpoint ? n.dot(*viewpoint - p) < 0 : n.dot(p - centroid.head<3>()) < 0;
    if (flip)
      n = -n;
    pcl::PointNormal q;
    q.getVector3fMap() = p;
    q.getNormalVector3fMap() = n;
    q.curvature = normals[i].curvature;
    m.cloud->push_back(q);
  }
  m.cloud->is_dense = true;
  if (m.cloud->size() < PointCloudModel::kMinPoints)
    throw Error(name + ": too few points with a surface normal (" + std::to_string(m.cloud->size()) + ")");
  return m;
}

bool RegistrationMethod::prepared(int obj_id) const
{
  std::lock_guard<std::mutex> lock(mutex_);
  return trained_.count(obj_id) > 0;
}

double RegistrationMethod::prepare(const ObjectModel& model)
{
  if (prepared(model.obj_id))
    return 0;
  const auto t0 = StageClock::now();
  train(model);
  const double s = secondsSince(t0);
  std::lock_guard<std::mutex> lock(mutex_);
  trained_[model.obj_id] = s;
  return s;
}

namespace {
// Seconds this thread's current estimate() spent waiting in lockUntimed().
thread_local double t_untimed_wait = 0;
} // namespace

std::unique_lock<std::mutex> RegistrationMethod::lockUntimed(std::mutex& m)
{
  const auto t0 = StageClock::now();
  std::unique_lock<std::mutex> lock(m);
  t_untimed_wait += secondsSince(t0);
  return lock;
}

MethodResult RegistrationMethod::estimate(const MethodInput& input)
{
  t_untimed_wait = 0;
  const auto t0 = StageClock::now();
  MethodResult r;
  try {
    if (!input.model)
      throw Error("no object model");
    if (!prepared(input.model->obj_id))
      throw Error("object " + std::to_string(input.model->obj_id) + " was not prepared");
    if (!input.crop)
      throw Error("no crop cloud");
    r = run(input);
    if (r.ok && !r.pose.matrix().allFinite()) {
      r.ok = false;
      r.error = "non-finite pose";
    }
    // A score that is not a number ranks as 0 (it cannot be ordered).
    if (!std::isfinite(r.score))
      r.score = 0;
    for (auto& h : r.hypotheses)
      if (!std::isfinite(h.score))
        h.score = 0;
    if (r.ok && r.hypotheses.empty())
      r.hypotheses.push_back({r.pose, r.score});
  }
  catch (const std::exception& e) {
    r = MethodResult();
    r.error = e.what();
  }
  r.seconds = secondsSince(t0) - t_untimed_wait;
  return r;
}

MethodOptions MethodOptions::parse(const std::string& spec, std::string* name)
{
  MethodOptions o;
  std::size_t colon = spec.find(':');
  *name = spec.substr(0, colon);
  while (colon != std::string::npos) {
    const std::size_t next = spec.find(':', colon + 1);
    const std::string item = spec.substr(colon + 1, next == std::string::npos ? std::string::npos : next - colon - 1);
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      throw Error("method '" + spec + "': expected key=value after ':', got '" + item + "'");
    const std::string key = item.substr(0, eq);
    if (!o.values_.emplace(key, item.substr(eq + 1)).second)
      throw Error("method '" + spec + "': option '" + key + "' given twice");
    o.read_[key] = false;
    colon = next;
  }
  return o;
}

double MethodOptions::number(const std::string& key, double fallback)
{
  const auto it = values_.find(key);
  if (it == values_.end())
    return fallback;
  read_[key] = true;
  std::size_t pos = 0;
  double v = 0;
  try {
    v = std::stod(it->second, &pos);
  }
  catch (const std::exception&) {
    pos = 0;
  }
  if (pos != it->second.size() || !std::isfinite(v))
    throw Error("method option '" + key + "': expected a number, got '" + it->second + "'");
  return v;
}

std::string MethodOptions::text(const std::string& key, const std::string& fallback)
{
  const auto it = values_.find(key);
  if (it == values_.end())
    return fallback;
  read_[key] = true;
  return it->second;
}

std::vector<std::string> MethodOptions::unread() const
{
  std::vector<std::string> out;
  for (const auto& [k, r] : read_)
    if (!r)
      out.push_back(k);
  return out;
}

std::vector<std::pair<std::string, std::string>> MethodOptions::takeUnread()
{
  std::vector<std::pair<std::string, std::string>> out;
  for (auto& [k, r] : read_)
    if (!r) {
      out.emplace_back(k, values_.at(k));
      r = true;
    }
  return out;
}

namespace {

struct Registry {
  std::mutex mutex;
  std::vector<std::pair<std::string, MethodFactory>> factories;
};

Registry& registry()
{
  static Registry* r = [] {
    auto* reg = new Registry;
    using namespace detail;
    reg->factories = {
        {"icp", [](MethodOptions&) { return makeIcpMethod(); }},
        {"pcl-ppf", [](MethodOptions& o) { return makePclPpfMethod(PpfRefinement::None, o); }},
        {"pcl-ppf+icp", [](MethodOptions& o) { return makePclPpfMethod(PpfRefinement::Icp, o); }},
        {"pcl-ppf+refine", [](MethodOptions& o) { return makePclPpfMethod(PpfRefinement::Pool, o); }},
        {"cv-ppf", [](MethodOptions& o) { return makeCvPpfMethod(0, o); }},
        {"cv-ppf+icp", [](MethodOptions& o) { return makeCvPpfMethod(1, o); }},
        {"cv-ppf+pcl-icp", [](MethodOptions& o) { return makeCvPpfMethod(2, o); }},
        {"fpfh-sac+icp", [](MethodOptions& o) { return makeFpfhSacMethod(o); }},
    };
    return reg;
  }();
  return *r;
}

} // namespace

void registerMethod(const std::string& name, MethodFactory factory)
{
  auto& reg = registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  for (auto& [n, f] : reg.factories)
    if (n == name) {
      f = std::move(factory);
      return;
    }
  reg.factories.emplace_back(name, std::move(factory));
}

void registerMethod(const std::string& name, std::function<std::unique_ptr<RegistrationMethod>()> factory)
{
  registerMethod(name, MethodFactory([name, factory](MethodOptions& o) {
                   if (!o.empty())
                     throw Error("method '" + name + "' takes no options");
                   return factory();
                 }));
}

std::unique_ptr<RegistrationMethod> createMethod(const std::string& spec)
{
  std::string name;
  MethodOptions options = MethodOptions::parse(spec, &name);
  auto& reg = registry();
  MethodFactory f;
  {
    std::lock_guard<std::mutex> lock(reg.mutex);
    for (auto& [n, g] : reg.factories)
      if (n == name)
        f = g;
  }
  if (!f) {
    std::string known;
    for (const auto& n : methodNames())
      known += (known.empty() ? "" : ", ") + n;
    throw Error("unknown method '" + name + "' (known: " + known + ")");
  }
  auto method = f(options);
  const auto unread = options.unread();
  if (!unread.empty())
    throw Error("method '" + spec + "': " + name + " has no option '" + unread.front() + "'");
  return method;
}

std::vector<std::string> methodNames()
{
  auto& reg = registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  std::vector<std::string> names;
  for (const auto& [n, f] : reg.factories)
    names.push_back(n);
  return names;
}

} // namespace hocp::eval
