#include "overlay.h"

#include <hocp/render/atomic_file.h>
#include <hocp/render/rasterizer.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace hocp::apps {

Rgb overlayColour(std::size_t i)
{
  static const Rgb kPalette[] = {{0, 230, 0},   {255, 140, 0},  {255, 0, 255}, {255, 230, 0},  {255, 40, 40},
                                 {60, 120, 255}, {160, 255, 60}, {255, 120, 180}, {170, 90, 255}, {140, 90, 40}};
  return kPalette[i % (sizeof kPalette / sizeof kPalette[0])];
}

Silhouette rendererSilhouette(std::shared_ptr<const ObjectRenderer> renderer)
{
  return [renderer](const Pose& pose, LabelImage& labels) {
    DepthImage depth;
    renderer->render(pose, depth, &labels);
  };
}

Silhouette objectSilhouette(const Mesh& mesh, const Intrinsics& K)
{
  if (!mesh.triangles.empty())
    return rendererSilhouette(std::make_shared<MeshObjectRenderer>(mesh, K));
  // The renderer points into the cloud: both live in the closure.
  auto cloud = std::make_shared<const PointCloudModel>(makePointCloudModel(mesh.vertices, mesh.name));
  auto renderer = std::make_shared<const CloudRenderer>(*cloud, K);
  return [cloud, renderer](const Pose& pose, LabelImage& labels) {
    DepthImage depth;
    renderer->render(pose, depth, &labels);
  };
}

namespace {

cv::Scalar bgr(const Rgb& c) { return cv::Scalar(c.b, c.g, c.r); }

void drawOutline(cv::Mat& img, LabelImage& labels, const cv::Scalar& colour, int thickness)
{
  if (labels.width != img.cols || labels.height != img.rows)
    return;
  cv::Mat mask(labels.height, labels.width, CV_16UC1, labels.data.data());
  cv::Mat bin = mask > 0;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(img, contours, -1, colour, thickness, cv::LINE_8); // crisp: exact colours
}

void drawOutline(cv::Mat& img, const Silhouette& silhouette, const Pose& pose, const cv::Scalar& colour,
                 int thickness)
{
  LabelImage labels;
  silhouette(pose, labels);
  drawOutline(img, labels, colour, thickness);
}

} // namespace

std::vector<std::uint8_t> renderOverlay(const DepthImage& depth, const Intrinsics& K, const Silhouette& silhouette,
                                        const Overlay& overlay)
{
  if (depth.width != K.width || depth.height != K.height || depth.empty())
    throw Error("overlay: the depth image is " + std::to_string(depth.width) + "x" + std::to_string(depth.height) +
                ", the camera " + std::to_string(K.width) + "x" + std::to_string(K.height));
  // Grey: near bright, far dark, between the 2nd and 98th depth percentiles so that a few
  // far points do not flatten the contrast.
  std::vector<float> z;
  for (float v : depth.data)
    if (v > 0 && std::isfinite(v))
      z.push_back(v);
  float zmin = 0, zmax = 1;
  if (!z.empty()) {
    std::sort(z.begin(), z.end());
    zmin = z[z.size() * 2 / 100];
    zmax = z[std::min(z.size() - 1, z.size() * 98 / 100)];
  }
  const float range = std::max(1e-6f, zmax - zmin);
  cv::Mat gray(depth.height, depth.width, CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x) {
      const float v = depth(x, y);
      if (v > 0 && std::isfinite(v))
        gray.at<std::uint8_t>(y, x) = std::uint8_t(230 - 200 * std::clamp((v - zmin) / range, 0.f, 1.f));
    }
  cv::Mat img;
  cv::cvtColor(gray, img, cv::COLOR_GRAY2BGR);

  if (overlay.box)
    cv::rectangle(img, cv::Rect(overlay.box->x, overlay.box->y, overlay.box->width, overlay.box->height),
                  cv::Scalar(255, 255, 0), 1);
  // The ground truth is white on a dark halo (visible on the grey depth); the halo goes
  // under the estimates and the white line over them, so an estimate that coincides with
  // the ground truth shows as its colour either side of a white line.
  LabelImage gt_labels;
  if (overlay.ground_truth) {
    silhouette(*overlay.ground_truth, gt_labels);
    drawOutline(img, gt_labels, cv::Scalar(0, 0, 0), 3);
  }
  for (const auto& p : overlay.poses)
    drawOutline(img, silhouette, p.pose, bgr(p.colour), std::max(1, p.thickness));
  if (overlay.ground_truth)
    drawOutline(img, gt_labels, cv::Scalar(255, 255, 255), 1);

  // Legend, bottom left: a colour sample and the label per entry, on a dark panel.
  std::vector<std::pair<std::string, cv::Scalar>> legend;
  if (overlay.ground_truth)
    legend.emplace_back("ground truth", cv::Scalar(255, 255, 255));
  for (const auto& p : overlay.poses)
    if (!p.label.empty())
      legend.emplace_back(p.label, bgr(p.colour));
  const double font = 0.45;
  const int line = 16;
  if (!legend.empty()) {
    int w = 0;
    for (const auto& [text, c] : legend) {
      int base = 0;
      w = std::max(w, cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, font, 1, &base).width);
    }
    const int h = line * int(legend.size()) + 6;
    const cv::Rect panel(0, std::max(0, img.rows - h), std::min(img.cols, w + 34), std::min(img.rows, h));
    cv::Mat roi = img(panel);
    roi *= 0.25;
    for (std::size_t i = 0; i < legend.size(); ++i) {
      const int y = panel.y + 4 + line * int(i) + line / 2;
      cv::line(img, {4, y}, {22, y}, legend[i].second, 2);
      cv::putText(img, legend[i].first, {28, y + 5}, cv::FONT_HERSHEY_SIMPLEX, font, legend[i].second, 1,
                  cv::LINE_AA);
    }
  }
  if (!overlay.title.empty()) {
    const cv::Rect strip(0, 0, img.cols, std::min(img.rows, 22));
    img(strip).setTo(cv::Scalar(0, 0, 0));
    cv::putText(img, overlay.title, {6, 16}, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
  }
  return std::vector<std::uint8_t>(img.data, img.data + img.total() * img.elemSize());
}

void writeOverlayPng(const std::string& path, const DepthImage& depth, const Intrinsics& K,
                     const Silhouette& silhouette, const Overlay& overlay)
{
  std::vector<std::uint8_t> bgr = renderOverlay(depth, K, silhouette, overlay);
  const cv::Mat img(depth.height, depth.width, CV_8UC3, bgr.data());
  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", img, png))
    throw Error("cannot encode the overlay '" + path + "'");
  try {
    writeStringAtomically(path, std::string(png.begin(), png.end()));
  }
  catch (const std::exception& e) {
    throw Error("cannot write the overlay '" + path + "': " + e.what());
  }
}

} // namespace hocp::apps
