// hocp_check_dataset: compares a generated dataset with the real sequence it was made from
// (doc/dataset.md, check b). For the instances of the dataset's frames it prints
//  - the fraction whose bbox_obj equals BOP's, and whose px_count_all is within 1%;
//  - Pearson correlation of our visib_fract with BOP's (measured on the real depth) and
//    the fraction with ours >= BOP - 0.1;
// for the dataset as generated (its scene_gt_info.json) and for variants re-rendered in
// memory from its dataset_config.json (plain scene / distractors, with and without the
// sensor model). Writes overlays of the rendered silhouettes on the real RGB frames.
#include "cli.h"

#include <hocp/eval/make_dataset.h>
#include <hocp/core/atomic_file.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace hocp;

namespace {

struct Pair {
  bop::GtInfo ours, ref;
};

struct Stats {
  int n = 0;
  double bbox_equal = 0, px_all_1pct = 0, pearson = 0, ours_ge_ref = 0, mean_ours = 0, mean_ref = 0,
         mean_abs_px_all = 0;
};

Stats computeStats(const std::vector<Pair>& pairs)
{
  Stats s;
  s.n = int(pairs.size());
  if (pairs.empty())
    return s;
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  for (const auto& p : pairs) {
    const auto& a = p.ours.bbox_obj;
    const auto& b = p.ref.bbox_obj;
    if (a.x == b.x && a.y == b.y && a.width == b.width && a.height == b.height)
      s.bbox_equal += 1;
    const double rel = p.ref.px_count_all > 0
                           ? std::abs(double(p.ours.px_count_all - p.ref.px_count_all)) / p.ref.px_count_all
                           : (p.ours.px_count_all == 0 ? 0.0 : 1.0);
    s.mean_abs_px_all += rel;
    if (rel <= 0.01)
      s.px_all_1pct += 1;
    const double x = p.ours.visib_fract, y = p.ref.visib_fract;
    if (x >= y - 0.1)
      s.ours_ge_ref += 1;
    sx += x;
    sy += y;
    sxx += x * x;
    syy += y * y;
    sxy += x * y;
  }
  const double n = double(pairs.size());
  s.bbox_equal /= n;
  s.px_all_1pct /= n;
  s.ours_ge_ref /= n;
  s.mean_abs_px_all /= n;
  s.mean_ours = sx / n;
  s.mean_ref = sy / n;
  const double cov = sxy / n - s.mean_ours * s.mean_ref;
  const double vx = sxx / n - s.mean_ours * s.mean_ours, vy = syy / n - s.mean_ref * s.mean_ref;
  s.pearson = (vx > 0 && vy > 0) ? cov / std::sqrt(vx * vy) : 0.0;
  return s;
}

void printStats(const std::string& name, const Stats& s)
{
  std::printf("%-34s %5d  %9.4f  %10.4f  %8.4f  %12.4f  %9.3f  %8.3f  %9.5f\n", name.c_str(), s.n, s.bbox_equal,
              s.px_all_1pct, s.pearson, s.ours_ge_ref, s.mean_ours, s.mean_ref, s.mean_abs_px_all);
}

void printHeader()
{
  std::printf("%-34s %5s  %9s  %10s  %8s  %12s  %9s  %8s  %9s\n", "variant", "inst", "bbox_eq", "px_all<=1%", "pearson",
              "ours>=bop-.1", "visib_us", "visib_bop", "|dpx_all|");
}

/// Instance index in the reference frame of each instance of `ours` (matched by object
/// id and occurrence), -1 if none.
std::vector<int> matchInstances(const bop::Frame& ours, const bop::Frame& ref)
{
  std::vector<int> out;
  std::vector<bool> used(ref.gt.size(), false);
  for (const auto& g : ours.gt) {
    int best = -1;
    double best_d = 1e9;
    for (std::size_t j = 0; j < ref.gt.size(); ++j)
      if (!used[j] && ref.gt[j].obj_id == g.obj_id) {
        const double d = (ref.gt[j].pose.translation() - g.pose.translation()).norm();
        if (d < best_d) {
          best_d = d;
          best = int(j);
        }
      }
    if (best >= 0)
      used[std::size_t(best)] = true;
    out.push_back(best);
  }
  return out;
}

std::string frameFile(const char* prefix, int scene_id, int im_id)
{
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06d_%06d.png", prefix, scene_id, im_id);
  return name;
}

void writePng(const std::string& path, const cv::Mat& image)
{
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png))
    throw Error("cannot encode '" + path + "'");
  writeStringAtomically(path, std::string(png.begin(), png.end()));
}

cv::Vec3b instanceColour(int k)
{
  static const cv::Vec3b c[] = {{0, 255, 0},   {255, 0, 0},   {0, 0, 255},   {0, 255, 255},
                                {255, 0, 255}, {255, 255, 0}, {0, 128, 255}, {255, 128, 0}};
  return c[k % 8];
}

} // namespace

int main(int argc, char** argv)
{
  std::string src, dataset, out, split = "test";
  bool variants = true, overwrite = false;
  const int parsed = cli::run("hocp_check_dataset", [&] {
    cli::CommandLine args("hocp_check_dataset",
                          "usage: hocp_check_dataset --src BOP_ROOT --dataset DIR --out DIR [options]\n"
                          "Compares a generated dataset with the real sequence it was made from "
                          "(doc/dataset.md, check b): boxes, visible fractions, and DIR/overlay_S_I.png and "
                          "DIR/depth_S_I.png for each dataset frame whose source frame has an RGB image.");
    args.text("src", "BOP_ROOT", "the real BOP dataset (e.g. ../shared/data/lmo)")
        .text("dataset", "DIR", "the dataset hocp_make_dataset wrote from it")
        .text("out", "DIR", "the overlays' folder")
        .text("split", "NAME", "split folder (default test)")
        .flag("no-variants", "only the dataset as generated, not the variants re-rendered in memory")
        .flag("overwrite", "replace existing overlays");
    if (!args.parse(argc, argv))
      return 0;
    src = args.required("src");
    dataset = args.required("dataset");
    out = args.required("out");
    split = args.str("split", split);
    variants = !args.has("no-variants");
    overwrite = args.has("overwrite");
    return -1; // go on
  });
  if (parsed != -1)
    return parsed;

  try {
    if (fs::exists(out) && !fs::is_directory(out))
      throw Error("--out: '" + out + "' exists and is not a folder");
    const auto ref_scenes = bop::readSplit(src, split);
    const auto our_scenes = bop::readSplit(dataset, split);
    std::map<int, const bop::Scene*> ref_by_id;
    for (const auto& s : ref_scenes)
      ref_by_id[s.scene_id] = &s;

    // Before any work: the dataset's depth PNGs (type and size, from their headers), and
    // the outputs, which are not replaced without --overwrite.
    for (const auto& os : our_scenes)
      bop::checkDepthFiles(os);
    for (const auto& os : our_scenes) {
      const auto it = ref_by_id.find(os.scene_id);
      if (it == ref_by_id.end())
        continue; // refused below
      for (const auto& [im_id, of] : os.frames) {
        if (!it->second->frames.count(im_id) || !fs::exists(bop::rgbPath(*it->second, im_id)))
          continue;
        for (std::size_t i = 0; i < of.gt.size(); ++i)
          for (bool visible : {false, true})
            if (!fs::exists(bop::maskPath(os, im_id, int(i), visible)))
              throw Error(os.dir + "/scene_gt.json [" + std::to_string(im_id) + "]: instance " + std::to_string(i) +
                          " has no mask '" + bop::maskPath(os, im_id, int(i), visible) + "'");
        for (const char* prefix : {"overlay", "depth"}) {
          const fs::path p = fs::path(out) / frameFile(prefix, os.scene_id, im_id);
          if (fs::exists(p) && !overwrite)
            throw Error("'" + p.string() + "' exists (pass --overwrite to replace it)");
        }
      }
    }

    dataset::MakeDatasetOptions cfg;
    const std::string cfg_path = dataset + "/dataset_config.json";
    const bool have_cfg = fs::exists(cfg_path);
    if (have_cfg)
      cfg = dataset::readDatasetConfig(cfg_path);
    cfg.src = src;

    std::vector<Pair> as_written;
    struct Variant {
      std::string name;
      dataset::MakeDatasetOptions o;
      std::vector<Pair> pairs;
    };
    std::vector<Variant> vars;
    if (variants) {
      auto add = [&](const std::string& name, int distractors, bool sensor) {
        Variant v{name, cfg, {}};
        v.o.scene.distractors.count = distractors;
        v.o.sensor = sensor;
        vars.push_back(v);
      };
      const int nd = cfg.scene.distractors.count;
      add("rendered: plain, no sensor", 0, false);
      add("rendered: plain, sensor", 0, true);
      if (nd > 0) {
        add("rendered: " + std::to_string(nd) + " distractors, no sensor", nd, false);
        add("rendered: " + std::to_string(nd) + " distractors, sensor", nd, true);
      }
    }
    dataset::MeshMap meshes;
    if (!vars.empty()) {
      std::vector<int> ids;
      for (const auto& s : our_scenes)
        for (const auto& [im, f] : s.frames)
          for (const auto& g : s.frames.at(im).gt)
            ids.push_back(g.obj_id);
      for (const auto& s : ref_scenes)
        for (const auto& [im, f] : s.frames)
          for (const auto& g : f.gt)
            ids.push_back(g.obj_id);
      meshes = dataset::loadModels(src + "/models", ids);
    }

    fs::create_directories(out);
    int overlays = 0, table_frames = 0;
    std::vector<double> inlier_gaps, all_gaps;
    std::map<int, int> height_outliers, axis_outliers;
    for (const auto& os : our_scenes) {
      auto it = ref_by_id.find(os.scene_id);
      if (it == ref_by_id.end())
        throw Error("scene " + std::to_string(os.scene_id) + " of the dataset is not in " + src);
      const bop::Scene& rs = *it->second;
      for (const auto& [im_id, of] : os.frames) {
        auto rf_it = rs.frames.find(im_id);
        if (rf_it == rs.frames.end())
          throw Error("frame " + std::to_string(im_id) + " is not in the source scene");
        const bop::Frame& rf = rf_it->second;
        if (rf.info.empty() || of.info.empty())
          throw Error("frame " + std::to_string(im_id) + ": scene_gt_info.json missing");
        const std::vector<int> match = matchInstances(of, rf);
        for (std::size_t i = 0; i < of.gt.size(); ++i)
          if (match[i] >= 0)
            as_written.push_back({of.info[i], rf.info[std::size_t(match[i])]});

        // Variants: re-render this frame (same kept objects as the dataset).
        std::vector<bool> keep(rf.gt.size(), false);
        for (int m : match)
          if (m >= 0)
            keep[std::size_t(m)] = true;
        for (std::size_t vi = 0; vi < vars.size(); ++vi) {
          auto& v = vars[vi];
          const auto r = dataset::renderBopFrame(rf, rs.scene_id, meshes, v.o, keep);
          if (vi == 0 && !r.scene.table.gaps.empty()) {
            const auto& t = r.scene.table;
            ++table_frames;
            for (std::size_t k = 0; k < t.gaps.size(); ++k) {
              const int obj = rf.gt[std::size_t(r.instance_index[k])].obj_id;
              if (t.height_inlier[k])
                inlier_gaps.push_back(t.gaps[k]);
              else
                ++height_outliers[obj];
              if (!t.axis_inlier[k])
                ++axis_outliers[obj];
              all_gaps.push_back(t.gaps[k]);
            }
          }
          for (std::size_t k = 0; k < r.instance_index.size(); ++k)
            v.pairs.push_back({dataset::toGtInfo(r.render.instances[k]), rf.info[std::size_t(r.instance_index[k])]});
        }

        // Overlay on the real RGB frame, if there is one.
        const std::string rgb_path = bop::rgbPath(rs, im_id);
        if (!fs::exists(rgb_path))
          continue;
        cv::Mat rgb = cv::imread(rgb_path, cv::IMREAD_COLOR);
        if (rgb.empty())
          throw Error("cannot read '" + rgb_path + "'");
        cv::Mat vis = rgb.clone();
        for (std::size_t i = 0; i < of.gt.size(); ++i) {
          const cv::Mat full = cv::imread(bop::maskPath(os, im_id, int(i), false), cv::IMREAD_GRAYSCALE);
          const cv::Mat visib = cv::imread(bop::maskPath(os, im_id, int(i), true), cv::IMREAD_GRAYSCALE);
          if (full.empty() || visib.empty() || full.size() != rgb.size())
            throw Error("masks of frame " + std::to_string(im_id) + " instance " + std::to_string(i) +
                        " missing or of the wrong size");
          const cv::Vec3b c = instanceColour(int(i));
          for (int y = 0; y < rgb.rows; ++y)
            for (int x = 0; x < rgb.cols; ++x)
              if (visib.at<std::uint8_t>(y, x)) {
                cv::Vec3b& p = vis.at<cv::Vec3b>(y, x);
                for (int ch = 0; ch < 3; ++ch)
                  p[ch] = std::uint8_t(0.6 * p[ch] + 0.4 * c[ch]);
              }
          std::vector<std::vector<cv::Point>> contours;
          cv::findContours(full.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
          cv::drawContours(vis, contours, -1, cv::Scalar(c[0], c[1], c[2]), 1);
          const auto& b = of.info[i].bbox_obj;
          cv::putText(vis, std::to_string(of.gt[i].obj_id), cv::Point(b.x, std::max(10, b.y - 2)),
                      cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(c[0], c[1], c[2]), 1);
        }
        const std::string path = (fs::path(out) / frameFile("overlay", os.scene_id, im_id)).string();
        writePng(path, vis);
        std::printf("overlay: %s\n", path.c_str());
        {
          // The generated depth beside it: 0.4 m (white) .. 2 m (black), no depth = red.
          const DepthImage d = bop::readFrameDepth(os, im_id);
          cv::Mat dv(d.height, d.width, CV_8UC3);
          for (int y = 0; y < d.height; ++y)
            for (int x = 0; x < d.width; ++x) {
              const float z = d(x, y);
              if (!(z > 0)) {
                dv.at<cv::Vec3b>(y, x) = cv::Vec3b(0, 0, 200);
                continue;
              }
              const double g = std::clamp(255.0 * (2.0 - z) / 1.6, 0.0, 255.0);
              dv.at<cv::Vec3b>(y, x) = cv::Vec3b::all(std::uint8_t(g));
            }
          const std::string dpath = (fs::path(out) / frameFile("depth", os.scene_id, im_id)).string();
          writePng(dpath, dv);
          std::printf("depth:   %s\n", dpath.c_str());
        }
        ++overlays;
      }
    }
    std::printf("\nreference (BOP, real depth): %s; dataset: %s%s\n", src.c_str(), dataset.c_str(),
                have_cfg ? "" : " (no dataset_config.json: variants use the defaults)");
    std::printf("benchmark.md reference: bbox_eq >= 0.99, px_all<=1%% ~1, pearson ~0.77, "
                "ours>=bop-.1 ~0.99\n\n");
    printHeader();
    printStats("dataset as written", computeStats(as_written));
    for (const auto& v : vars)
      printStats(v.name, computeStats(v.pairs));
    if (table_frames > 0) {
      auto med = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v.empty() ? 0.0 : v[v.size() / 2];
      };
      std::printf("\ntable fit over %d frames: median gap of the support objects %.1f mm, "
                  "median gap of all objects %.1f mm\n",
                  table_frames, 1e3 * med(inlier_gaps), 1e3 * med(all_gaps));
      std::printf("  objects dropped from the height fit (obj: frames):");
      for (const auto& [o, c] : height_outliers)
        std::printf(" %d: %d", o, c);
      std::printf("\n  objects dropped from the normal (obj: frames):");
      for (const auto& [o, c] : axis_outliers)
        std::printf(" %d: %d", o, c);
      std::printf("\n");
    }
    if (overlays == 0)
      std::printf("(no RGB frame of the source matches a dataset frame: no overlays)\n");
  }
  catch (const std::exception& e) {
    std::cerr << "hocp_check_dataset: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
