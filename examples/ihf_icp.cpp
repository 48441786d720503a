// Tutorial part 3 (doc/tutorial.md): pcl::IterativeHoughForestRegistration on an
// organized cloud, then pcl::IterativeClosestPoint from the forest's pose.
//
//   ihf_icp --forest object.ihf [--cloud scene.pcd --box x,y,w,h]
//
// Without --cloud it generates the cluttered demo scene as an organized cloud and checks
// both poses against the ground truth: the exit status is 1 if the final pose is wrong.
#include <hocp/eval/method.h>   // makeObjectModel: surface samples of the mesh
#include <hocp/eval/metrics.h>  // addError, isCorrect
#include <hocp/eval/targets.h>  // coarseBox
#include <hocp/registration/ihf_registration.h>
#include <hocp/render/pcl_conversions.h> // depthToCloud
#include <hocp/render/synthetic.h>

#include <pcl/common/io.h>
#include <pcl/io/pcd_io.h>
#include <pcl/registration/icp.h>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

namespace {

// Model-to-camera pose as an isometry, for the error metric.
hocp::Pose toPose(const Eigen::Matrix4f& T)
{
  hocp::Pose pose;
  pose.matrix() = T.cast<double>();
  return pose;
}

} // namespace

int main(int argc, char** argv)
{
  std::string forest_path, cloud_path, box_text;
  bool bad = argc % 2 == 0; // options come in pairs
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string arg = argv[i];
    if (arg == "--forest")
      forest_path = argv[i + 1];
    else if (arg == "--cloud")
      cloud_path = argv[i + 1];
    else if (arg == "--box")
      box_text = argv[i + 1];
    else
      bad = true;
  }
  if (bad || forest_path.empty() || cloud_path.empty() != box_text.empty()) {
    std::fprintf(stderr, "usage: ihf_icp --forest object.ihf [--cloud scene.pcd --box x,y,w,h]\n");
    return 2;
  }

  try {
    pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ> ihf;
    ihf.loadForest(forest_path); // throws hocp::Error for a missing or damaged file
    const hocp::IhfModel& forest = *ihf.getForest();
    // ICP below reads the pixels that clutter removal kept: run every iteration (by
    // default they wait until the refined pose fits badly, and a fitting one keeps the box).
    hocp::IhfOptions every_iteration = ihf.getOptions();
    every_iteration.iterate_below = 0;
    ihf.setOptions(every_iteration);
    // The source: the object's points in the model frame: 4000 surface samples of a mesh
    // forest, or the scan's points of a forest trained from a point cloud.
    const hocp::eval::ObjectModel object = forest.fromCloud()
                                               ? hocp::eval::makeObjectModel(1, forest.cloud)
                                               : hocp::eval::makeObjectModel(1, forest.mesh, forest.info.diameter);
    Cloud::Ptr model_points(new Cloud);
    pcl::copyPointCloud(*object.cloud, *model_points);

    // The target: an organized scene cloud (width x height, NaN where there is no depth).
    Cloud::Ptr scene_cloud(new Cloud);
    hocp::Box box;
    std::unique_ptr<hocp::ClutteredScene> scene;
    if (cloud_path.empty()) {
      if (forest.info.name != hocp::makeDemoObject().name)
        throw hocp::Error("the generated scene holds the demo object, not '" + forest.info.name +
                          "': pass --cloud and --box");
      hocp::ClutteredSceneOptions scene_options;
      scene_options.seed = 2;
      scene = hocp::makeClutteredScene(hocp::makeDemoObject(), scene_options);
      scene_cloud = hocp::depthToCloud(scene->depth, scene->K);
      box = hocp::eval::coarseBox(scene->object_box, scene_options.seed, 0, 0, 0);
    }
    else {
      if (pcl::io::loadPCDFile(cloud_path, *scene_cloud) != 0)
        throw hocp::Error("cannot read the point cloud '" + cloud_path + "'");
      std::vector<int> b;
      std::stringstream ss(box_text);
      for (std::string item; std::getline(ss, item, ',');)
        b.push_back(std::stoi(item)); // throws std::invalid_argument / out_of_range
      if (b.size() != 4)
        throw hocp::Error("--box needs x,y,w,h");
      box = {b[0], b[1], b[2], b[3]};
    }
    if (!scene_cloud->isOrganized())
      throw hocp::Error("the scene cloud must be organized (a width x height image of points)");
    box = box.clipped(int(scene_cloud->width), int(scene_cloud->height));

    // 1. The forest: its pose is the model-to-camera transform.
    ihf.setInputSource(model_points);
    ihf.setInputTarget(scene_cloud);
    ihf.setBox(box);
    Cloud aligned;
    ihf.align(aligned);
    if (!ihf.hasFoundPose()) {
      std::fprintf(stderr, "ihf_icp: the forest found no pose: %s\n", ihf.getFailureReason().c_str());
      return 1;
    }
    if (!ihf.hasConverged()) // a pose, but a refinement iteration lost the object
      std::printf("forest: not converged (%s)\n", ihf.getFailureReason().c_str());
    const Eigen::Matrix4f T_ihf = ihf.getFinalTransformation();
    std::printf("forest: score %.3f after %zu iterations, %.0f ms\n", ihf.getScore(),
                ihf.getResult().iterations.size(), 1e3 * ihf.getResult().seconds);

    // 2. ICP on the scene points the forest kept (its clutter removal), from scene to
    // model: the model's unseen back then attracts nothing. Invert the result. The
    // forest's pose is close (here within 1 cm): a tight correspondence distance keeps
    // the table under the object from pulling the model into it.
    const hocp::Image<std::uint8_t>& kept = ihf.getResult().kept; // box-sized mask
    if (kept.width != box.width || kept.height != box.height)
      throw hocp::Error("the kept mask does not match the box");
    Cloud::Ptr object_points(new Cloud);
    for (int y = 0; y < box.height; ++y)
      for (int x = 0; x < box.width; ++x) {
        const pcl::PointXYZ& p = (*scene_cloud)(box.x + x, box.y + y);
        if (kept(x, y) && std::isfinite(p.z))
          object_points->push_back(p);
      }
    pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
    icp.setInputSource(object_points);
    icp.setInputTarget(model_points);
    icp.setMaxCorrespondenceDistance(0.025 * forest.info.diameter);
    icp.setMaximumIterations(50);
    Cloud refined;
    icp.align(refined, T_ihf.inverse());
    if (!icp.hasConverged()) {
      std::fprintf(stderr, "ihf_icp: ICP did not converge\n");
      return 1;
    }
    const Eigen::Matrix4f T_icp = icp.getFinalTransformation().inverse();
    std::printf("icp: converged on %zu scene points\n", object_points->size());
    std::printf("pose (model to camera):\n");
    for (int r = 0; r < 3; ++r)
      std::printf("  %9.5f %9.5f %9.5f   %8.4f\n", T_icp(r, 0), T_icp(r, 1), T_icp(r, 2), T_icp(r, 3));

    if (scene) {
      std::vector<Eigen::Vector3f> points;
      for (const auto& p : *model_points)
        points.emplace_back(p.x, p.y, p.z);
      const double d = forest.info.diameter;
      const double add_ihf = hocp::eval::addError(points, scene->object_pose, toPose(T_ihf));
      const double add_icp = hocp::eval::addError(points, scene->object_pose, toPose(T_icp));
      std::printf("\nground truth: ADD forest %.1f mm, forest + ICP %.1f mm (%.3f diameters): %s\n",
                  1e3 * add_ihf, 1e3 * add_icp, add_icp / d,
                  hocp::eval::isCorrect(add_icp, d, 0.10) ? "correct (<= 0.10)" : "WRONG (> 0.10)");
      return hocp::eval::isCorrect(add_icp, d, 0.10) ? 0 : 1;
    }
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "ihf_icp: %s\n", e.what());
    return 1;
  }
  return 0;
}
