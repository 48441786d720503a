// An outside project's use of an installed HoCP, as a PCL user writes it: a scene from the
// render module, HoCP descriptors with pcl::HoCPEstimation and the object registered with
// pcl::IterativeHoughForestRegistration, for PointXYZ and PointXYZRGB clouds (instantiated
// in the library), and with the benchmark's "ihf" method from the installed registry;
// other_point_type.cpp takes a type the library does not instantiate through
// PCL_NO_PRECOMPILE. Exits non-zero if a check fails.
#include <hocp/eval/ihf_methods.h>
#include <hocp/features/hocp_estimation.h>
#include <hocp/registration/ihf_registration.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include <pcl/common/io.h>

#include <cmath>
#include <cstdio>

// other_point_type.cpp: the descriptors of `cloud` computed as PointXYZL points.
pcl::PointCloud<pcl::HoCPSignature128> describeAsLabelled(const pcl::PointCloud<pcl::PointXYZ>& cloud, double diameter);

namespace {

int failures = 0;
void check(bool ok, const char* what)
{
  std::printf("consumer: %s %s\n", ok ? "ok  " : "FAIL", what);
  failures += !ok;
}

bool sameDescriptors(const pcl::PointCloud<pcl::HoCPSignature128>& a, const pcl::PointCloud<pcl::HoCPSignature128>& b)
{
  if (a.size() != b.size() || a.empty())
    return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (int k = 0; k < 128; ++k)
      if (!(a[i].histogram[k] == b[i].histogram[k] || (std::isnan(a[i].histogram[k]) && std::isnan(b[i].histogram[k]))))
        return false;
  return true;
}

template <typename Point>
pcl::PointCloud<pcl::HoCPSignature128> describe(const typename pcl::PointCloud<Point>::Ptr& cloud, double diameter)
{
  pcl::HoCPEstimation<Point, pcl::HoCPSignature128> hocp;
  hocp.setInputCloud(cloud);
  hocp.setModelDiameter(diameter);
  hocp.setPatchStride(8);
  pcl::PointCloud<pcl::HoCPSignature128> out;
  hocp.compute(out);
  return out;
}

template <typename Point>
Eigen::Matrix4f registerObject(const std::shared_ptr<const hocp::IhfModel>& forest,
                               const typename pcl::PointCloud<Point>::Ptr& model,
                               const typename pcl::PointCloud<Point>::Ptr& scene, const hocp::Box& box, bool& converged)
{
  pcl::IterativeHoughForestRegistration<Point, Point> ihf;
  ihf.setForest(forest);
  ihf.setInputSource(model);
  ihf.setInputTarget(scene);
  ihf.setBox(box);
  pcl::PointCloud<Point> aligned;
  ihf.align(aligned);
  converged = ihf.hasConverged() && aligned.size() == model->size();
  return ihf.getFinalTransformation();
}

} // namespace

int main()
{
  const hocp::Mesh object = hocp::makeDemoObject();
  hocp::ClutteredSceneOptions so;
  so.seed = 3;
  so.table = false;
  so.distractors = 0;
  so.occluder = false;
  const auto scene = hocp::makeClutteredScene(object, so);
  const auto xyz = hocp::depthToCloud(scene->depth, scene->K);
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr rgb(new pcl::PointCloud<pcl::PointXYZRGB>);
  pcl::copyPointCloud(*xyz, *rgb);

  const auto on_xyz = describe<pcl::PointXYZ>(xyz, object.diameter());
  check(on_xyz.size() > 20, "pcl::HoCPEstimation<PointXYZ> describes the scene");
  check(sameDescriptors(on_xyz, describe<pcl::PointXYZRGB>(rgb, object.diameter())),
        "pcl::HoCPEstimation<PointXYZRGB> gives the PointXYZ descriptors");
  check(sameDescriptors(on_xyz, describeAsLabelled(*xyz, object.diameter())),
        "pcl::HoCPEstimation<PointXYZL> (PCL_NO_PRECOMPILE) gives the PointXYZ descriptors");

  // A small forest (seconds to train): the test needs one good pose.
  hocp::IhfTrainingOptions o = hocp::IhfTrainingOptions::quick(0.8);
  o.views.rolls_deg = {-20, 0, 20};
  o.scales = {1.0, 1.41};
  o.patches_per_view = 30;
  o.forest.max_depth = 16;
  o.forest.templates = 10;
  o.forest.thresholds = 15;
  const std::shared_ptr<const hocp::IhfModel> forest = hocp::trainIhf(object, o);
  const hocp::SurfaceSamples samples = hocp::sampleSurface(object, 2000, 1);
  pcl::PointCloud<pcl::PointXYZ>::Ptr model(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : samples.points)
    model->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr model_rgb(new pcl::PointCloud<pcl::PointXYZRGB>);
  pcl::copyPointCloud(*model, *model_rgb);
  bool converged = false, converged_rgb = false;
  const Eigen::Matrix4f T = registerObject<pcl::PointXYZ>(forest, model, xyz, scene->object_box, converged);
  const Eigen::Matrix4f T_rgb =
      registerObject<pcl::PointXYZRGB>(forest, model_rgb, rgb, scene->object_box, converged_rgb);
  const double error = (T.block<3, 1>(0, 3).cast<double>() - scene->object_pose.translation()).norm();
  std::printf("consumer: PointXYZ pose %.1f mm from the true one\n", 1e3 * error);
  check(converged && error < 0.01, "pcl::IterativeHoughForestRegistration<PointXYZ, PointXYZ> registers the object");
  check(converged_rgb && T_rgb == T,
        "pcl::IterativeHoughForestRegistration<PointXYZRGB, PointXYZRGB> gives the same pose");

  // The benchmark's method interface, as a user comparing the forest with their own method
  // runs it: "ihf" from the registry, on the crop every method gets.
  auto forests = std::make_shared<hocp::eval::ForestSource>();
  forests->add(1, forest);
  hocp::eval::registerIhfMethods(forests);
  const hocp::eval::ObjectModel object_model = hocp::eval::makeObjectModel(1, object, object.diameter());
  hocp::eval::MethodInput in;
  in.depth = &scene->depth;
  in.K = scene->K;
  in.box = scene->object_box;
  in.crop = hocp::depthToCloud(scene->depth, scene->K, scene->object_box);
  in.model = &object_model;
  const auto ihf = hocp::eval::createMethod("ihf");
  ihf->prepare(object_model);
  const hocp::eval::MethodResult r = ihf->estimate(in);
  const double method_error = (r.pose.translation() - scene->object_pose.translation()).norm();
  check(r.ok && method_error < 0.01 && !r.stages.empty(),
        "hocp::eval::createMethod(\"ihf\") registers the object and reports its stages");
  return failures == 0 ? 0 : 1;
}
