// hocp_register: registers a trained object in one depth image given a coarse 2D box;
// prints the pose (and each iteration's) and can write an overlay PNG.
#include "cli.h"

#include <hocp/eval/bop.h>
#include <hocp/registration/ihf.h>
#include <hocp/render/rasterizer.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace {

const char* kUsage =
    "usage: hocp_register --forest F.ihf --depth D.png --camera CAM --box x,y,w,h [options]\n"
    "  --camera CAM          BOP camera.json (fx, fy, cx, cy, width, height) or fx,fy,cx,cy\n"
    "  --depth-scale S       PNG value * S = millimetres (default 1, as in BOP)\n"
    "  --iterations K        refinement iterations (default 5)\n"
    "  --ihf-options k=v,... other inference options, e.g. stride=6,silhouette_mask=1\n"
    "  --overlay OUT.png     depth image with the pose outline of every iteration\n"
    "  --overwrite           replace an existing overlay\n";

hocp::Intrinsics readCamera(const std::string& spec, int width, int height)
{
  hocp::Intrinsics K;
  K.width = width;
  K.height = height;
  if (std::filesystem::exists(spec)) {
    std::ifstream f(spec);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(f);
      K.fx = j.at("fx").get<double>();
      K.fy = j.at("fy").get<double>();
      K.cx = j.at("cx").get<double>();
      K.cy = j.at("cy").get<double>();
      if (j.contains("width") && (j.at("width").get<int>() != width || j.at("height").get<int>() != height))
        throw hocp::Error("camera '" + spec + "' is for " + std::to_string(j.at("width").get<int>()) + "x" +
                          std::to_string(j.at("height").get<int>()) + " images, the depth image is " +
                          std::to_string(width) + "x" + std::to_string(height));
    }
    catch (const nlohmann::json::exception& e) {
      throw hocp::Error("camera file '" + spec + "': " + e.what());
    }
  }
  else {
    std::vector<double> v;
    std::stringstream ss(spec);
    for (std::string item; std::getline(ss, item, ',');)
      v.push_back(hocp::cli::Args::parseNumber("--camera", item));
    if (v.size() != 4)
      throw std::invalid_argument("--camera: '" + spec + "' is neither a file nor fx,fy,cx,cy");
    K.fx = v[0];
    K.fy = v[1];
    K.cx = v[2];
    K.cy = v[3];
  }
  K.validate();
  return K;
}

void writeOverlay(const std::string& path, const hocp::DepthImage& depth, const hocp::Intrinsics& K,
                  const hocp::Box& box, const hocp::IhfModel& model, const hocp::IhfResult& r)
{
  float zmin = 1e9f, zmax = 0;
  for (float z : depth.data)
    if (z > 0) {
      zmin = std::min(zmin, z);
      zmax = std::max(zmax, z);
    }
  cv::Mat gray(depth.height, depth.width, CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x)
      if (depth(x, y) > 0)
        gray.at<std::uint8_t>(y, x) = std::uint8_t(230 - 200 * (depth(x, y) - zmin) / std::max(1e-6f, zmax - zmin));
  cv::Mat img;
  cv::cvtColor(gray, img, cv::COLOR_GRAY2BGR);
  cv::rectangle(img, cv::Rect(box.x, box.y, box.width, box.height), cv::Scalar(255, 255, 0), 1);
  const hocp::DepthRenderer renderer(K);
  for (std::size_t k = 0; k < r.iterations.size(); ++k) {
    hocp::DepthImage d;
    hocp::LabelImage labels;
    renderer.render({hocp::RenderItem{&model.mesh, r.iterations[k].pose, 1}}, d, &labels);
    cv::Mat mask(depth.height, depth.width, CV_16UC1, labels.data.data());
    cv::Mat bin = mask > 0;
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    const bool last = k + 1 == r.iterations.size();
    const double f = r.iterations.size() > 1 ? double(k) / (r.iterations.size() - 1) : 1.0;
    const cv::Scalar colour = last ? cv::Scalar(0, 255, 0) : cv::Scalar(0, 80 + 100 * f, 255);
    cv::drawContours(img, contours, -1, colour, last ? 2 : 1);
  }
  cv::putText(img, "orange: iterations, green: output", {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255});
  const std::string tmp = path + ".tmp.png";
  if (!cv::imwrite(tmp, img))
    throw hocp::Error("cannot write '" + path + "'");
  std::filesystem::rename(tmp, path);
}

} // namespace

int main(int argc, char** argv)
{
  using namespace hocp;
  try {
    const cli::Args args(argc, argv,
                         {"--forest", "--depth", "--camera", "--box", "--depth-scale", "--iterations", "--overlay",
                          "--ihf-options"},
                         {"--overwrite", "--help", "-h"});
    if (args.has("--help") || args.has("-h")) {
      std::printf("%s", kUsage);
      return 0;
    }
    const std::string overlay = args.str("--overlay");
    if (!overlay.empty() && std::filesystem::exists(overlay) && !args.has("--overwrite"))
      throw std::invalid_argument("'" + overlay + "' exists (use --overwrite to replace it)");
    const auto model = IhfModel::load(args.required("--forest"));
    const DepthImage depth = bop::readDepthPng(args.required("--depth"), args.num("--depth-scale", 1.0));
    const Intrinsics K = readCamera(args.required("--camera"), depth.width, depth.height);
    const auto b = args.list("--box", {});
    if (b.size() != 4)
      throw std::invalid_argument("--box takes x,y,w,h");
    const Box box{int(b[0]), int(b[1]), int(b[2]), int(b[3])};
    IhfOptions io;
    setIhfOptions(io, args.str("--ihf-options"));
    io.iterations = int(args.num("--iterations", io.iterations));
    const IhfResult r = IhfEstimator(model, io).estimate(depth, K, box);
    if (!r.ok) {
      std::fprintf(stderr, "hocp_register: no pose: %s\n", r.error.c_str());
      return 1;
    }
    for (std::size_t k = 0; k < r.iterations.size(); ++k) {
      const auto& it = r.iterations[k];
      const Eigen::Vector3d t = it.pose.translation() * 1e3;
      std::printf("iteration %zu: t = [%.1f %.1f %.1f] mm, score %.4f, %zu pixels, %zu patches, %.1f ms"
                  " (features %.1f, forest %.1f, modes %.1f)\n",
                  k, t.x(), t.y(), t.z(), it.score, it.pixels, it.patches, it.seconds * 1e3,
                  it.seconds_features * 1e3, it.seconds_forest * 1e3, it.seconds_modes * 1e3);
    }
    for (std::size_t i = 0; i < r.top.size(); ++i) {
      const auto& h = r.top[i];
      const Eigen::Vector3d t = h.pose.translation() * 1e3;
      const double angle = Eigen::AngleAxisd(h.pose.linear().transpose() * r.pose.linear()).angle();
      std::printf("hypothesis %zu: t = [%.1f %.1f %.1f] mm, %.1f deg from the output, votes %.4f, fit %.3f\n", i,
                  t.x(), t.y(), t.z(), angle * 180 / M_PI, h.votes, h.fit);
    }
    const Eigen::Matrix3d R = r.pose.linear();
    const Eigen::Vector3d t = r.pose.translation() * 1e3;
    std::printf("pose (model to camera, BOP convention):\nR = %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f %.6f\n"
                "t = %.3f %.3f %.3f (mm)\nscore %.4f, %.1f ms\n",
                R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2), t.x(), t.y(),
                t.z(), r.score, r.seconds * 1e3);
    if (!overlay.empty()) {
      writeOverlay(overlay, depth, K, box.clipped(depth.width, depth.height), *model, r);
      std::printf("overlay: %s\n", overlay.c_str());
    }
  }
  catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "hocp_register: %s\n%s", e.what(), kUsage);
    return 2;
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "hocp_register: %s\n", e.what());
    return 1;
  }
  return 0;
}
