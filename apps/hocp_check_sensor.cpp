// hocp_check_sensor: the Kinect v1 sensor model against a real Kinect v1 scan
// (doc/dataset.md, check a). The real organized cloud is meshed (neighbouring pixels
// with small depth jumps are connected), the mesh is rendered from the same camera
// (fx = fy = 525, cx = 319.5, cy = 239.5, pixel_center 0), the sensor model is applied,
// and the result is compared with the real scan: valid-pixel fractions overall and near
// depth discontinuities, the side of the missing-depth bands next to foreground edges
// (projector shadow), and the depth step versus depth (distinct depth values).
#include "cli.h"

#include <hocp/render/pcl_conversions.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/sensor_model.h>

#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <vector>

using namespace hocp;

namespace {

struct StepRow {
  double z0, z1;
  int levels;
  double median_step_mm;
};

/// Median gap between consecutive distinct depth values (in whole mm, as the sensor and
/// the BOP PNGs store them) per depth bin.
std::vector<StepRow> stepsVersusDepth(const DepthImage& d, double bin = 0.1)
{
  std::map<int, std::set<int>> bins; // bin -> distinct mm values
  for (float z : d.data)
    if (z > 0) {
      const int mm = int(std::lround(z * 1e3));
      bins[int(std::floor(z / bin))].insert(mm);
    }
  std::vector<StepRow> rows;
  for (const auto& [b, values] : bins) {
    if (values.size() < 6)
      continue;
    std::vector<int> v(values.begin(), values.end()), gaps;
    for (std::size_t i = 1; i < v.size(); ++i)
      gaps.push_back(v[i] - v[i - 1]);
    std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
    rows.push_back({b * bin, (b + 1) * bin, int(values.size()), double(gaps[gaps.size() / 2])});
  }
  return rows;
}

/// Pixels within `radius` of a depth discontinuity of `ref` (a valid/invalid boundary or a
/// jump > 2% z between 4-neighbours).
Image<std::uint8_t> nearDiscontinuity(const DepthImage& ref, int radius)
{
  const int W = ref.width, H = ref.height;
  Image<std::uint8_t> edge(W, H, 0), out(W, H, 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x + 1 < W; ++x)
      for (int k = 0; k < 2; ++k) {
        const int xn = x + (k == 0), yn = y + (k == 1);
        if (!ref.inside(xn, yn))
          continue;
        const float a = ref(x, y), b = ref(xn, yn);
        if ((a > 0) != (b > 0) || (a > 0 && std::abs(a - b) > 0.02f * std::max(a, b)))
          edge(x, y) = edge(xn, yn) = 1;
      }
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (edge(x, y))
        for (int dy = -radius; dy <= radius; ++dy)
          for (int dx = -radius; dx <= radius; ++dx)
            if (out.inside(x + dx, y + dy))
              out(x + dx, y + dy) = 1;
  return out;
}

/// Missing pixels directly left / right of foreground edges: for each row, each jump where
/// a valid pixel is nearer by > 5 cm than the last valid pixel on the other side of a run
/// of missing pixels; counts the missing run lengths on the left and on the right side.
void shadowSides(const DepthImage& d, long& left, long& right, long& edges_left, long& edges_right)
{
  left = right = edges_left = edges_right = 0;
  for (int y = 0; y < d.height; ++y) {
    int last_valid = -1;
    for (int x = 0; x < d.width; ++x) {
      if (!(d(x, y) > 0))
        continue;
      if (last_valid >= 0 && x - last_valid > 1 && x - last_valid <= 40) {
        const float zl = d(last_valid, y), zr = d(x, y);
        const int gap = x - last_valid - 1;
        if (zr < zl - 0.05f) { // foreground on the right: gap on its left side
          left += gap;
          ++edges_left;
        }
        else if (zl < zr - 0.05f) {
          right += gap;
          ++edges_right;
        }
      }
      last_valid = x;
    }
  }
}

/// Triangles between neighbouring pixels whose depths differ by <= 2% z + 4 mm.
Mesh meshFromDepth(const DepthImage& depth, const Intrinsics& K)
{
  const int W = depth.width, H = depth.height;
  Mesh mesh;
  std::vector<int> vid(std::size_t(W) * H, -1);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (depth(x, y) > 0) {
        vid[std::size_t(y) * W + x] = int(mesh.vertices.size());
        mesh.vertices.push_back(K.backproject(x, y, depth(x, y)).cast<float>());
      }
  auto connected = [&](int a, int b) {
    const float za = mesh.vertices[a].z(), zb = mesh.vertices[b].z();
    return std::abs(za - zb) <= 0.02f * std::max(za, zb) + 0.004f;
  };
  for (int y = 0; y + 1 < H; ++y)
    for (int x = 0; x + 1 < W; ++x) {
      const int a = vid[std::size_t(y) * W + x], b = vid[std::size_t(y) * W + x + 1];
      const int c = vid[std::size_t(y + 1) * W + x], d = vid[std::size_t(y + 1) * W + x + 1];
      auto tri = [&](int i, int j, int k) {
        if (i >= 0 && j >= 0 && k >= 0 && connected(i, j) && connected(j, k) && connected(i, k))
          mesh.triangles.emplace_back(i, j, k);
      };
      tri(a, b, c);
      tri(b, d, c);
    }
  return mesh;
}

/// Fills runs of <= max_run missing pixels of a row that have depth on both sides with the
/// farther of the two (the background, where shadows and edge losses fall).
DepthImage fillRowGaps(const DepthImage& d, int max_run)
{
  DepthImage out = d;
  for (int y = 0; y < d.height; ++y) {
    int last = -1;
    for (int x = 0; x < d.width; ++x) {
      if (!(d(x, y) > 0))
        continue;
      if (last >= 0 && x - last > 1 && x - last - 1 <= max_run) {
        const float z = std::max(d(last, y), d(x, y));
        for (int k = last + 1; k < x; ++k)
          out(k, y) = z;
      }
      last = x;
    }
  }
  return out;
}

double validFraction(const DepthImage& d, const Image<std::uint8_t>* region = nullptr)
{
  long n = 0, v = 0;
  for (std::size_t i = 0; i < d.data.size(); ++i) {
    if (region && !region->data[i])
      continue;
    ++n;
    if (d.data[i] > 0)
      ++v;
  }
  return n ? double(v) / n : 0.0;
}

} // namespace

/** The shared data folder: --data, else $HOCP_DATA, else the one beside the source tree. */
static std::string dataFolder(const cli::CommandLine& args)
{
  if (args.has("data"))
    return args.str("data");
  if (const char* env = std::getenv("HOCP_DATA"); env && *env)
    return env;
  return HOCP_DEFAULT_DATA;
}

int main(int argc, char** argv)
{
  std::string pcd;
  KinectV1Options opt;
  const int parsed = cli::run("hocp_check_sensor", [&] {
    cli::CommandLine args("hocp_check_sensor",
                          "usage: hocp_check_sensor [--pcd FILE] [options]\n"
                          "Checks the Kinect v1 sensor model (the depth every benchmark scene is rendered with) "
                          "against a real Kinect v1 scan (doc/dataset.md, check a): the scan is meshed, rendered "
                          "from its own camera through the model, and the two are compared: valid pixels overall "
                          "and near depth edges, the side of the projector shadow, and the depth step versus "
                          "depth.");
    args.text("pcd", "FILE",
              "organized 640x480 Kinect v1 cloud (default DATA/pcl_milk/milk_cartoon_all_small_clorox.pcd)")
        .text("data", "DIR", "the shared data folder (default $HOCP_DATA, else " HOCP_DEFAULT_DATA ")")
        .integer("seed", "N", "seed of the sensor noise")
        .number("baseline", "M", "the model's projector-camera baseline, metres")
        .number("coefficient", "C", "the model's depth quantisation coefficient");
    if (!args.parse(argc, argv))
      return 0;
    pcd = args.has("pcd") ? args.str("pcd") : dataFolder(args) + "/pcl_milk/milk_cartoon_all_small_clorox.pcd";
    const long long seed = args.integer("seed", (long long)(opt.seed));
    if (seed < 0)
      throw cli::UsageError("--seed must be >= 0");
    opt.seed = std::uint64_t(seed);
    opt.baseline = args.num("baseline", opt.baseline);
    opt.quantisation_coefficient = args.num("coefficient", opt.quantisation_coefficient);
    return -1; // go on
  });
  if (parsed != -1)
    return parsed;

  pcl::PointCloud<pcl::PointXYZ> cloud;
  try {
    cloud = loadPcdXyz(pcd, "--pcd"); // checks the header first: PCL can crash on a foreign file
  }
  catch (const std::exception& e) {
    std::cerr << "hocp_check_sensor: " << e.what() << "\n";
    return 1;
  }
  if (cloud.width != 640 || cloud.height != 480) {
    std::cerr << "hocp_check_sensor: --pcd '" << pcd << "' is not an organized 640x480 cloud (it is " << cloud.width
              << "x" << cloud.height << ")\n";
    return 1;
  }
  try {
    Intrinsics K;
    K.fx = K.fy = 525;
    K.cx = 319.5;
    K.cy = 239.5;
    K.width = 640;
    K.height = 480;
    K.pixel_center = 0;
    const int W = 640, H = 480;

    // Real depth image and its mesh.
    DepthImage real(W, H, 0.f);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const auto& p = cloud.at(x, y);
        if (std::isfinite(p.z) && p.z > 0)
          real(x, y) = p.z;
      }
    const double median_z = medianValidDepth(real);
    if (median_z == 0)
      throw Error("--pcd '" + pcd + "' has no valid point (every z is NaN or <= 0)");
    checkDepthUnits(median_z, "--pcd '" + pcd + "'"); // the sensor model works in metres
    const Mesh mesh = meshFromDepth(real, K);
    const DepthImage clean = DepthRenderer(K).render(mesh, Pose::Identity());
    const DepthImage sim = applyKinectV1(clean, K, opt);
    // The same with the real scan's short row gaps filled with the background first, so
    // that the clean render has no sensor holes of its own and the model's holes can be
    // compared with the real ones pixel by pixel.
    const DepthImage filled = fillRowGaps(real, 40);
    const Mesh fmesh = meshFromDepth(filled, K);
    const DepthImage fclean = DepthRenderer(K).render(fmesh, Pose::Identity());
    const DepthImage fsim = applyKinectV1(fclean, K, opt);
    const auto near_real = nearDiscontinuity(real, 3);
    std::printf("real scan: %s\n", pcd.c_str());
    std::printf("mesh: %zu vertices, %zu triangles (filled: %zu triangles)\n\n", mesh.vertices.size(),
                mesh.triangles.size(), fmesh.triangles.size());
    std::printf("valid-pixel fraction        overall   within 3 px of a real discontinuity\n");
    std::printf("  real scan                 %.4f    %.4f\n", validFraction(real), validFraction(real, &near_real));
    std::printf("  mesh render (clean)       %.4f    %.4f\n", validFraction(clean), validFraction(clean, &near_real));
    std::printf("  mesh render + sensor      %.4f    %.4f\n", validFraction(sim), validFraction(sim, &near_real));
    {
      // Gap-filled comparison, restricted to pixels the filled clean render covers.
      const auto near_f = nearDiscontinuity(fclean, 3);
      Image<std::uint8_t> cover(W, H, 0), cover_near(W, H, 0);
      long tp = 0, fp = 0, fn = 0;
      for (std::size_t i = 0; i < cover.data.size(); ++i) {
        cover.data[i] = fclean.data[i] > 0;
        cover_near.data[i] = cover.data[i] && near_f.data[i];
        if (!cover.data[i])
          continue;
        const bool rm = !(real.data[i] > 0), sm = !(fsim.data[i] > 0);
        tp += rm && sm;
        fp += !rm && sm;
        fn += rm && !sm;
      }
      std::printf("\nwith the real scan's row gaps (<= 40 px) filled by the background before "
                  "meshing,\non the pixels the filled mesh covers:\n");
      std::printf("                            overall   within 3 px of a discontinuity\n");
      std::printf("  real scan                 %.4f    %.4f\n", validFraction(real, &cover),
                  validFraction(real, &cover_near));
      std::printf("  filled render + sensor    %.4f    %.4f\n", validFraction(fsim, &cover),
                  validFraction(fsim, &cover_near));
      std::printf("  missing in both %ld px, only in the model %ld px, only in the real scan "
                  "%ld px (IoU %.3f)\n",
                  tp, fp, fn, tp + fp + fn ? double(tp) / double(tp + fp + fn) : 0.0);
    }
    // What each part removes on its own, relative to the clean render.
    struct Part {
      const char* name;
      bool KinectV1Options::*flag;
    };
    const Part parts[] = {{"projector shadow", &KinectV1Options::projector_shadow},
                          {"grazing angles", &KinectV1Options::grazing_dropout},
                          {"lateral jitter", &KinectV1Options::lateral_jitter},
                          {"range limits", &KinectV1Options::range_limits},
                          {"random dropouts", &KinectV1Options::random_dropout}};
    long clean_valid = 0;
    for (float z : clean.data)
      clean_valid += z > 0;
    std::printf("\npixels of the clean render each part alone invalidates:\n");
    for (const auto& p : parts) {
      KinectV1Options one = opt;
      for (const auto& q : parts)
        one.*(q.flag) = false;
      one.axial_noise = one.quantisation = false;
      one.*(p.flag) = true;
      const DepthImage r = applyKinectV1(clean, K, one);
      const DepthImage fr = applyKinectV1(fclean, K, one);
      long lost = 0, flost = 0, fvalid = 0;
      for (std::size_t i = 0; i < r.data.size(); ++i) {
        lost += clean.data[i] > 0 && !(r.data[i] > 0);
        flost += fclean.data[i] > 0 && !(fr.data[i] > 0);
        fvalid += fclean.data[i] > 0;
      }
      std::printf("  %-18s %6.3f%%   (filled render: %6.3f%%)\n", p.name, 100.0 * lost / std::max(1L, clean_valid),
                  100.0 * flost / std::max(1L, fvalid));
    }

    long l, r, el, er;
    shadowSides(real, l, r, el, er);
    std::printf("\nmissing-pixel runs beside foreground edges (jump > 5 cm, run <= 40 px):\n");
    std::printf("  real scan: left of foreground %ld px at %ld edges, right %ld px at %ld edges\n", l, el, r, er);
    {
      // The model on a clean render that has no holes of its own beside edges: the mesh
      // render's gaps are the real scan's; count only what the model adds.
      DepthImage added(W, H, 0.f);
      for (std::size_t i = 0; i < added.data.size(); ++i)
        added.data[i] = clean.data[i];
      const auto mask = projectorShadowMask(clean, K, opt.baseline, opt.shadow_tolerance_px);
      long sl = 0, n = 0;
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
          if (mask(x, y)) {
            ++n;
            // Is the nearest foreground to the right (shadow on the left of it)?
            for (int k = 1; k < 40 && x + k < W; ++k)
              if (clean(x + k, y) > 0 && clean(x + k, y) < clean(x, y) - 0.05f) {
                ++sl;
                break;
              }
          }
      std::printf("  model:     %ld shadowed px on the clean render, %.1f%% of them left of a "
                  "nearer surface\n",
                  n, n ? 100.0 * sl / n : 0.0);
    }

    const auto rs = stepsVersusDepth(real), ss = stepsVersusDepth(sim);
    std::printf("\ndepth step versus depth (median gap of distinct mm values per 10 cm bin):\n");
    std::printf("  depth [m]     real: levels step[mm] c=step/z^2   model: levels step[mm]\n");
    std::map<double, StepRow> sm;
    for (const auto& s : ss)
      sm[s.z0] = s;
    std::vector<double> cs;
    for (const auto& row : rs) {
      const double zc = 0.5 * (row.z0 + row.z1);
      const double c = row.median_step_mm * 1e-3 / (zc * zc);
      cs.push_back(c);
      auto it = sm.find(row.z0);
      if (it != sm.end())
        std::printf("  %.1f-%.1f        %6d  %6.1f   %.5f           %6d  %6.1f\n", row.z0, row.z1, row.levels,
                    row.median_step_mm, c, it->second.levels, it->second.median_step_mm);
      else
        std::printf("  %.1f-%.1f        %6d  %6.1f   %.5f              -       -\n", row.z0, row.z1, row.levels,
                    row.median_step_mm, c);
    }
    if (!cs.empty()) {
      std::nth_element(cs.begin(), cs.begin() + cs.size() / 2, cs.end());
      std::printf("  median c over bins (real): %.5f 1/m (model uses %.5f: %.2f mm at 1 m)\n", cs[cs.size() / 2],
                  opt.quantisation_coefficient, opt.quantisation_coefficient * 1e3);
    }
  }
  catch (const std::exception& e) {
    std::cerr << "hocp_check_sensor: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
