#include "overlay.h"

#include <hocp/core/atomic_file.h>
#include <hocp/render/rasterizer.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace hocp::apps {

Rgb overlayColour(std::size_t i)
{
  // No magenta: it marks the removed clutter (as in hocp_view).
  static const Rgb kPalette[] = {{0, 230, 0},    {255, 140, 0},  {0, 160, 160},   {255, 230, 0},  {255, 40, 40},
                                 {60, 120, 255}, {160, 255, 60}, {255, 120, 180}, {120, 60, 200}, {140, 90, 40}};
  return kPalette[i % (sizeof kPalette / sizeof kPalette[0])];
}

Silhouette rendererSilhouette(std::shared_ptr<const ObjectRenderer> renderer)
{
  return [renderer](const Pose& pose, LabelImage& labels, DepthImage* depth) {
    DepthImage scratch;
    renderer->render(pose, depth ? *depth : scratch, &labels);
  };
}

Silhouette objectSilhouette(const Mesh& mesh, const Intrinsics& K)
{
  if (!mesh.triangles.empty())
    return rendererSilhouette(std::make_shared<MeshObjectRenderer>(mesh, K));
  // The renderer points into the cloud: both live in the closure.
  auto cloud = std::make_shared<const PointCloudModel>(makePointCloudModel(mesh.vertices, mesh.name));
  auto renderer = std::make_shared<const CloudRenderer>(*cloud, K);
  return [cloud, renderer](const Pose& pose, LabelImage& labels, DepthImage* depth) {
    DepthImage scratch;
    renderer->render(pose, depth ? *depth : scratch, &labels);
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

void drawOutline(cv::Mat& img, const Silhouette& silhouette, const Pose& pose, const cv::Scalar& colour, int thickness)
{
  LabelImage labels;
  silhouette(pose, labels, nullptr);
  drawOutline(img, labels, colour, thickness);
}

/** Fills the silhouette in `colour`, half over the grey, brighter where it is nearer. */
void fillShaded(cv::Mat& img, const Silhouette& silhouette, const Pose& pose, const Rgb& colour)
{
  LabelImage labels;
  DepthImage depth;
  silhouette(pose, labels, &depth);
  if (labels.width != img.cols || labels.height != img.rows || depth.width != img.cols || depth.height != img.rows)
    return;
  float zmin = std::numeric_limits<float>::infinity(), zmax = 0;
  for (std::size_t i = 0; i < labels.data.size(); ++i)
    if (labels.data[i] && depth.data[i] > 0) {
      zmin = std::min(zmin, depth.data[i]);
      zmax = std::max(zmax, depth.data[i]);
    }
  const float range = std::max(1e-6f, zmax - zmin);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const std::size_t i = std::size_t(y) * std::size_t(img.cols) + std::size_t(x);
      if (!labels.data[i] || !(depth.data[i] > 0))
        continue;
      const double light = 0.35 + 0.65 * (1.0 - (depth.data[i] - zmin) / range);
      cv::Vec3b& p = img.at<cv::Vec3b>(y, x);
      const double c[3] = {double(colour.b), double(colour.g), double(colour.r)};
      for (int k = 0; k < 3; ++k)
        p[k] = cv::saturate_cast<std::uint8_t>(0.4 * p[k] + 0.6 * light * c[k]);
    }
}

/** Tints the box's pixels with depth that the mask says were removed. */
void tintRemoved(cv::Mat& img, const DepthImage& depth, const Box& box, const Image<std::uint8_t>& kept)
{
  if (kept.width != box.width || kept.height != box.height)
    return;
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      const int u = box.x + x, v = box.y + y;
      if (u < 0 || v < 0 || u >= img.cols || v >= img.rows || kept(x, y) || !(depth(u, v) > 0))
        continue;
      cv::Vec3b& p = img.at<cv::Vec3b>(v, u);
      p = cv::Vec3b(cv::saturate_cast<std::uint8_t>(0.5 * p[0] + 110), std::uint8_t(0.5 * p[1]),
                    cv::saturate_cast<std::uint8_t>(0.5 * p[2] + 110));
    }
}

/** The box and as much again around it, with the image's aspect, inside the image. */
cv::Rect zoomRegion(const Box& box, const cv::Size& size)
{
  const double aspect = double(size.width) / size.height;
  double w = 2.0 * box.width, h = 2.0 * box.height;
  if (w / h < aspect)
    w = h * aspect;
  else
    h = w / aspect;
  w = std::min(w, double(size.width));
  h = std::min(h, double(size.height));
  const double cx = box.x + box.width / 2.0, cy = box.y + box.height / 2.0;
  const int x0 = int(std::clamp(cx - w / 2, 0.0, size.width - w)),
            y0 = int(std::clamp(cy - h / 2, 0.0, size.height - h));
  return cv::Rect(x0, y0, int(w), int(h)) & cv::Rect(0, 0, size.width, size.height);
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

  // Under the lines: the removed pixels' tint and the shaded silhouette.
  if (overlay.kept && overlay.box)
    tintRemoved(img, depth, *overlay.box, *overlay.kept);
  const auto silhouetteOf = [&](std::size_t k) -> const Silhouette& {
    return k < overlay.pose_silhouettes.size() ? overlay.pose_silhouettes[k] : silhouette;
  };
  for (const std::size_t k : overlay.shaded)
    if (k < overlay.poses.size())
      fillShaded(img, silhouetteOf(k), overlay.poses[k].pose, overlay.poses[k].colour);
  if (overlay.box)
    cv::rectangle(img, cv::Rect(overlay.box->x, overlay.box->y, overlay.box->width, overlay.box->height),
                  cv::Scalar(255, 255, 0), 1);
  // The ground truth is white on a dark halo (visible on the grey depth); the halo goes
  // under the estimates and the white line over them, so an estimate that coincides with
  // the ground truth shows as its colour either side of a white line.
  LabelImage gt_labels;
  if (overlay.ground_truth) {
    silhouette(*overlay.ground_truth, gt_labels, nullptr);
    drawOutline(img, gt_labels, cv::Scalar(0, 0, 0), 3);
  }
  for (std::size_t k = 0; k < overlay.poses.size(); ++k)
    drawOutline(img, silhouetteOf(k), overlay.poses[k].pose, bgr(overlay.poses[k].colour),
                std::max(1, overlay.poses[k].thickness));
  if (overlay.ground_truth)
    drawOutline(img, gt_labels, cv::Scalar(255, 255, 255), 1);
  std::string title = overlay.title;
  if (overlay.zoom && overlay.box) { // enlarged with whole pixels kept sharp
    const cv::Rect region = zoomRegion(*overlay.box, img.size());
    if (region.width < img.cols && region.height > 0) {
      cv::Mat zoomed;
      cv::resize(img(region), zoomed, img.size(), 0, 0, cv::INTER_NEAREST);
      img = zoomed;
      char z[48];
      std::snprintf(z, sizeof z, " (zoom x%.1f)", double(img.cols) / region.width);
      title += z;
    }
  }

  // Legend, bottom left: a colour sample and the label per entry, on a dark panel.
  std::vector<std::pair<std::string, cv::Scalar>> legend;
  if (overlay.ground_truth)
    legend.emplace_back("ground truth", cv::Scalar(255, 255, 255));
  if (overlay.kept && overlay.box)
    legend.emplace_back("removed clutter", cv::Scalar(200, 0, 200));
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
      cv::putText(img, legend[i].first, {28, y + 5}, cv::FONT_HERSHEY_SIMPLEX, font, legend[i].second, 1, cv::LINE_AA);
    }
  }
  if (!title.empty()) {
    const cv::Rect strip(0, 0, img.cols, std::min(img.rows, 22));
    img(strip).setTo(cv::Scalar(0, 0, 0));
    cv::putText(img, title, {6, 16}, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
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
