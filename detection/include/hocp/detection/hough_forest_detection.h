#pragma once
// pcl::HoughForestDetection: the detector (detector.h) the PCL way, on an organized cloud:
//
//   pcl::HoughForestDetection<pcl::PointXYZ> detection;
//   detection.addForest(8, "obj_000008.ihf");
//   detection.addForest(5, "obj_000005.ihf");
//   detection.setInputCloud(kinect_cloud);   // organized, metres
//   std::vector<hocp::DetectedInstance> found;
//   if (detection.detect(found))
//     for (const auto& d : found) use(d.obj_id, d.pose, d.confidence);
//
// The camera is fitted to the cloud's points unless setIntrinsics() gives it. detect()
// never throws for bad data: it returns false and getFailureReason() says why.
#include <hocp/detection/detector.h>

#include <pcl/common/io.h> // PCL_ERROR
#include <pcl/pcl_base.h>

#include <cmath>
#include <optional>
#include <string>
#include <vector>

namespace pcl {

/** \brief Every instance of several objects in an organized cloud, each object by its
 *  iterative Hough forest (hocp::Detector). */
template <typename PointT>
class HoughForestDetection : public PCLBase<PointT> {
public:
  using Ptr = shared_ptr<HoughForestDetection<PointT>>;            ///< as PCL's classes
  using ConstPtr = shared_ptr<const HoughForestDetection<PointT>>; ///< as PCL's classes

  /** \brief A detection with `options` (thresholds, proposals, inference). */
  explicit HoughForestDetection(const hocp::DetectorOptions& options = {}) : detector_(options) {}

  /** \brief Adds an object by its forest. \throws hocp::Error for a null or point-cloud forest. */
  void addForest(int obj_id, std::shared_ptr<const hocp::IhfModel> forest,
                 const hocp::ScoreCalibration& calibration = {})
  {
    detector_.addObject(obj_id, std::move(forest), calibration);
  }
  /** \brief Adds an object by its forest file. \throws hocp::Error for a missing or damaged file. */
  void addForest(int obj_id, const std::string& path, const hocp::ScoreCalibration& calibration = {})
  {
    addForest(obj_id, hocp::IhfModel::load(path), calibration);
  }
  /** \brief The camera of the clouds (else fitted to each cloud's points). */
  void setIntrinsics(const hocp::Intrinsics& K) { K_ = K; }

  /** \brief Detects in the input cloud. \returns false (getFailureReason() says why) for no
   *  object, no cloud, an unorganized cloud or one whose camera cannot be fitted. */
  bool detect(std::vector<hocp::DetectedInstance>& instances)
  {
    instances.clear();
    result_ = hocp::DetectionResult{};
    failure_.clear();
    const auto fail = [&](const std::string& why) {
      failure_ = why;
      PCL_ERROR("[pcl::HoughForestDetection::detect] %s\n", why.c_str());
      return false;
    };
    if (detector_.objects() == 0)
      return fail("no object: call addForest() first");
    if (!this->input_ || this->input_->empty())
      return fail("no input cloud: call setInputCloud() first");
    const auto& cloud = *this->input_;
    if (!cloud.isOrganized())
      return fail("the cloud must be organized (width x height image of points)");
    std::vector<Eigen::Vector3f> points(cloud.size());
    hocp::DepthImage depth(int(cloud.width), int(cloud.height), 0.f);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      points[i] = Eigen::Vector3f(cloud[i].x, cloud[i].y, cloud[i].z);
      if (std::isfinite(cloud[i].z) && cloud[i].z > 0)
        depth.data[i] = cloud[i].z;
    }
    hocp::Intrinsics K;
    try {
      K = K_ ? *K_ : hocp::fitIntrinsics(points, int(cloud.width), int(cloud.height));
    }
    catch (const std::exception& e) {
      return fail(std::string(e.what()) + "; call setIntrinsics()");
    }
    if (K.width != int(cloud.width) || K.height != int(cloud.height))
      return fail("setIntrinsics() is for " + std::to_string(K.width) + "x" + std::to_string(K.height) +
                  " images, the cloud is " + std::to_string(cloud.width) + "x" + std::to_string(cloud.height));
    result_ = detector_.detect(depth, K);
    instances = result_.instances;
    return true;
  }

  /** \brief Everything the last detect() found (proposals, candidates, timing). */
  const hocp::DetectionResult& getResult() const { return result_; }
  /** \brief Why the last detect() returned false (empty after success). */
  const std::string& getFailureReason() const { return failure_; }

private:
  hocp::Detector detector_;
  std::optional<hocp::Intrinsics> K_;
  hocp::DetectionResult result_;
  std::string failure_;
};

} // namespace pcl
