// Helpers shared by the baselines: voxel grids, scene normals, PCL ICP refinement and a
// geometric support score.
#include "baselines.h"

#include <pcl/common/transforms.h>
#include <pcl/features/normal_3d.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/registration/icp.h>

#include <cmath>

namespace hocp::eval::detail {

CloudXYZ::Ptr downsample(const CloudXYZ& cloud, double leaf)
{
  auto out = std::make_shared<CloudXYZ>();
  if (cloud.empty())
    return out;
  pcl::VoxelGrid<pcl::PointXYZ> vg;
  vg.setInputCloud(std::make_shared<CloudXYZ>(cloud));
  vg.setLeafSize(float(leaf), float(leaf), float(leaf));
  vg.filter(*out);
  return out;
}

CloudPN::Ptr downsample(const CloudPN& cloud, double leaf)
{
  auto tmp = std::make_shared<CloudPN>();
  auto out = std::make_shared<CloudPN>();
  if (cloud.empty())
    return out;
  pcl::VoxelGrid<pcl::PointNormal> vg;
  vg.setInputCloud(std::make_shared<CloudPN>(cloud));
  vg.setLeafSize(float(leaf), float(leaf), float(leaf));
  vg.filter(*tmp);
  for (auto p : tmp->points) {
    Eigen::Vector3f n = p.getNormalVector3fMap();
    const float len = n.norm();
    if (!(len > 0.3f) || !p.getVector3fMap().allFinite())
      continue; // opposite normals averaged away: a thin part, no reliable direction
    p.getNormalVector3fMap() = n / len;
    out->push_back(p);
  }
  out->is_dense = true;
  return out;
}

CloudPN::Ptr sceneWithNormals(const CloudXYZ& crop, double leaf, double radius)
{
  auto out = std::make_shared<CloudPN>();
  if (crop.size() < 3)
    return out;
  auto full = std::make_shared<CloudXYZ>(crop);
  auto ds = downsample(crop, leaf);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(ds);
  ne.setSearchSurface(full);
  ne.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
  ne.setRadiusSearch(radius);
  ne.setViewPoint(0, 0, 0);
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  for (std::size_t i = 0; i < ds->size(); ++i) {
    const auto& n = normals[i];
    if (!std::isfinite(n.normal_x) || !std::isfinite(n.normal_y) || !std::isfinite(n.normal_z))
      continue;
    pcl::PointNormal p;
    p.x = (*ds)[i].x;
    p.y = (*ds)[i].y;
    p.z = (*ds)[i].z;
    p.normal_x = n.normal_x;
    p.normal_y = n.normal_y;
    p.normal_z = n.normal_z;
    p.curvature = n.curvature;
    out->push_back(p);
  }
  out->is_dense = true;
  return out;
}

Eigen::Vector3d modelCentre(const ObjectModel& model)
{
  const auto b = model.mesh.bounds();
  return b.center().cast<double>();
}

CloudPN::Ptr gateToModel(const ObjectModel& model, const CloudPN& cloud, const Pose& pose, double margin)
{
  const Eigen::Vector3d c = pose * modelCentre(model);
  const double gate = (0.5 + margin) * model.diameter;
  auto out = std::make_shared<CloudPN>();
  for (const auto& p : cloud.points)
    if ((p.getVector3fMap().cast<double>() - c).norm() <= gate)
      out->push_back(p);
  out->is_dense = true;
  return out;
}

RefineResult refineIcp(const ObjectModel& model, const CloudXYZ& crop, const Pose& initial, double start_distance)
{
  RefineResult res;
  res.pose = initial;
  const double d = model.diameter;
  auto scene = downsample(crop, 0.025 * d);
  // Scene points in the model frame of the initial pose, gated to the model's bounding
  // sphere (plus the first correspondence distance) around its centre.
  const Pose inv = initial.inverse();
  const Eigen::Vector3d c = modelCentre(model);
  const double gate = 0.5 * d + start_distance * d;
  auto src = std::make_shared<CloudXYZ>();
  for (const auto& p : scene->points) {
    const Eigen::Vector3d q = inv * p.getVector3fMap().cast<double>();
    if ((q - c).norm() <= gate)
      src->push_back(pcl::PointXYZ(float(q.x()), float(q.y()), float(q.z())));
  }
  if (src->size() < 10)
    return res;
  // At most kMaxSource points (every k-th): ICP cost is linear in them.
  constexpr std::size_t kMaxSource = 1500;
  if (src->size() > kMaxSource) {
    auto thin = std::make_shared<CloudXYZ>();
    const double step = double(src->size()) / double(kMaxSource);
    for (std::size_t i = 0; i < kMaxSource; ++i)
      thin->push_back((*src)[std::size_t(double(i) * step)]);
    src = thin;
  }
  auto tgt = std::make_shared<CloudXYZ>();
  tgt->reserve(model.cloud->size());
  for (const auto& p : model.cloud->points)
    tgt->push_back(pcl::PointXYZ(p.x, p.y, p.z));

  pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
  icp.setInputTarget(tgt);
  icp.setInputSource(src);
  Eigen::Matrix4f T = Eigen::Matrix4f::Identity(); // model-frame correction: y = T q
  CloudXYZ aligned;
  bool any = false;
  for (double rel = start_distance; rel >= 0.02; rel *= 0.5) {
    icp.setMaxCorrespondenceDistance(rel * d);
    icp.setMaximumIterations(15);
    icp.setTransformationEpsilon(1e-6 * d * d); // squared translation: (0.001 d)^2
    icp.setEuclideanFitnessEpsilon(1e-12);
    icp.align(aligned, T);
    if (icp.hasConverged()) {
      T = icp.getFinalTransformation();
      any = true;
    }
  }
  if (!any || !T.allFinite())
    return res;
  Pose Td = Pose(T.cast<double>());
  res.pose = initial * Td.inverse();
  res.pose.linear() = Eigen::Quaterniond(res.pose.rotation()).normalized().toRotationMatrix();
  res.converged = true;
  return res;
}

double supportScore(const ObjectModel& model, const CloudXYZ& crop, const Pose& pose)
{
  const double d = model.diameter;
  auto scene = downsample(crop, 0.01 * d);
  if (scene->empty() || !model.cloud || model.cloud->empty())
    return 0;
  auto tgt = std::make_shared<CloudXYZ>();
  for (const auto& p : model.cloud->points)
    tgt->push_back(pcl::PointXYZ(p.x, p.y, p.z));
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(tgt);
  const Pose inv = pose.inverse();
  const float eps2 = float(0.03 * d * 0.03 * d);
  pcl::Indices idx(1);
  std::vector<float> d2(1);
  std::size_t hits = 0;
  for (const auto& p : scene->points) {
    const Eigen::Vector3d q = inv * p.getVector3fMap().cast<double>();
    if (tree.nearestKSearch(pcl::PointXYZ(float(q.x()), float(q.y()), float(q.z())), 1, idx, d2) > 0 && d2[0] <= eps2)
      ++hits;
  }
  return double(hits) / double(scene->size());
}

} // namespace hocp::eval::detail
