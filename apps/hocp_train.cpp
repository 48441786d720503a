// hocp_train: trains an iterative Hough forest for one mesh (or point-cloud model) and
// writes it as a .ihf file.
#include "cli.h"
#include "inputs.h"

#include <hocp/registration/ihf.h>
#include <hocp/render/stopwatch.h>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <filesystem>

#include <unistd.h>

namespace {

const char* kUsage =
    "usage: hocp_train --model MESH --out FOREST.ihf [options]\n"
    "       hocp_train --cloud-model CLOUD.pcd|ply --out FOREST.ihf [options]\n"
    "  --cloud-model FILE    train from a point cloud (a scan) instead of a mesh\n"
    "                        (doc/cloud_models.md)\n"
    "  --units mm|m|auto     lengths in the model file (default auto: > 10 units across = mm)\n"
    "  --view-cone X,Y,Z,DEG only views within DEG degrees of the direction X,Y,Z (model\n"
    "                        frame, from the object to the camera), e.g. the side a partial\n"
    "                        scan was taken from; widen --elevation if it excludes them\n"
    "  --level L             view-sphere subdivisions 0..3 (default 2: 162 directions)\n"
    "  --elevation MIN,MAX   degrees above the model's x-y plane (default -10,90)\n"
    "  --rolls A,B,...       in-plane rotations, degrees (default -45,-30,...,45)\n"
    "  --radii R,...         camera distances in metres (default 0.75)\n"
    "  --scales S,...        scale-space factors s_i (default 1,1.19,1.41,1.68,2)\n"
    "  --patches N           patches per view and scale (default 100)\n"
    "  --N N --g G --d D     IBS resolution, patch size, HoCP size (default 100, 0.3333, 256)\n"
    "  --window paper|fixed  patch window (default fixed: w = g N)\n"
    "  --max-abs-weight T    leave out control points with |w| > T (cells; fits IBS weights)\n"
    "  --solver fast|exact   weight solver when weights are needed (default fast: multilevel)\n"
    "  --trees T --depth D --min-leaf M --templates K --thresholds T\n"
    "                        forest (default 3, 25, 15, 20, 15)\n"
    "  --occlusion F         also train on a cluttered copy of every view: on a table, beside\n"
    "                        solids, an occluder hiding up to F (0..0.95) of the silhouette,\n"
    "                        Kinect noise, cropped by a coarse box (default 0: the object alone)\n"
    "  --background-patches N  patches on clutter per cluttered view and scale, labelled\n"
    "                        background: the forest learns a foreground probability (default 0)\n"
    "  --clutter-scales S,...  scales the cluttered copies are normalised at (default 1)\n"
    "  --occluder-meshes A,B,...  other objects (same --units) that occlude half of the\n"
    "                        cluttered copies instead of the box\n"
    "  --class-split P       chance a node with both classes splits by class (default 0.5)\n"
    "  --seed S --threads T  (same seed = same forest for any thread count)\n"
    "  --overwrite           replace an existing output file (the output's folder must exist and\n"
    "                        be writable; this is checked before training)\n";

} // namespace

int main(int argc, char** argv)
{
  using namespace hocp;
  try {
    const cli::Args args(argc, argv,
                         {"--model", "--out", "--units", "--level", "--elevation", "--rolls", "--radii",
                          "--scales", "--patches", "--N", "--g", "--d", "--window", "--max-abs-weight", "--solver", "--trees", "--depth",
                          "--min-leaf", "--templates", "--thresholds", "--seed", "--threads", "--cloud-model",
                          "--view-cone", "--occlusion", "--background-patches", "--class-split", "--clutter-scales", "--occluder-meshes"},
                         {"--overwrite", "--help", "-h"});
    if (args.has("--help") || args.has("-h")) {
      std::printf("%s", kUsage);
      return 0;
    }
    if (args.has("--model") == args.has("--cloud-model"))
      throw std::invalid_argument("give exactly one of --model MESH and --cloud-model CLOUD");
    const bool from_cloud = args.has("--cloud-model");
    const std::string model_path = from_cloud ? args.required("--cloud-model") : args.required("--model");
    // The output is checked before training, which can take hours.
    const std::string out = args.required("--out");
    {
      namespace fs = std::filesystem;
      const fs::path dir = fs::path(out).parent_path();
      if (fs::is_directory(out))
        throw std::invalid_argument("--out '" + out + "' is a folder; give a file name (e.g. object.ihf)");
      if (fs::exists(out) && !args.has("--overwrite"))
        throw std::invalid_argument("'" + out + "' exists (use --overwrite to replace it)");
      if (!dir.empty() && !fs::is_directory(dir))
        throw std::invalid_argument("--out '" + out + "': no folder '" + dir.string() + "'");
      if (::access(dir.empty() ? "." : dir.c_str(), W_OK) != 0)
        throw Error("--out '" + out + "': the folder '" + (dir.empty() ? "." : dir.string()) + "' is not writable");
    }
    const LengthUnit unit = apps::parseUnitsArg(args.str("--units", "auto"));
    Mesh mesh;
    PointCloudModel cloud;
    if (from_cloud)
      cloud = loadPointCloudModel(model_path, unit);
    else
      mesh = loadMesh(model_path, unit);
    apps::checkModelUnitsArg(from_cloud ? cloud.diameter() : mesh.diameter(), "model '" + model_path + "'");

    IhfTrainingOptions o;
    o.views.level = int(args.num("--level", o.views.level));
    const auto elev = args.list("--elevation", {o.views.min_elevation_deg, o.views.max_elevation_deg});
    if (elev.size() != 2)
      throw std::invalid_argument("--elevation takes MIN,MAX");
    o.views.min_elevation_deg = elev[0];
    o.views.max_elevation_deg = elev[1];
    o.views.rolls_deg = args.list("--rolls", o.views.rolls_deg);
    o.views.radii = args.list("--radii", o.views.radii);
    o.scales = args.list("--scales", o.scales);
    o.patches_per_view = int(args.num("--patches", o.patches_per_view));
    o.N = int(args.num("--N", o.N));
    o.hocp.g = args.num("--g", o.hocp.g);
    o.hocp.d = int(args.num("--d", o.hocp.d));
    if (args.has("--window")) { // otherwise the library's default
      const std::string window = args.str("--window", "");
      if (window != "paper" && window != "fixed")
        throw std::invalid_argument("--window must be paper or fixed");
      o.hocp.window = window == "fixed" ? WindowMode::Fixed : WindowMode::PaperLiteral;
    }
    if (args.has("--max-abs-weight"))
      o.hocp.max_abs_weight = float(args.num("--max-abs-weight", 0));
    const std::string solver = args.str("--solver", "fast");
    if (solver != "fast" && solver != "exact")
      throw std::invalid_argument("--solver must be fast or exact");
    o.hocp.solver = solver == "exact" ? WeightSolver::LeastSquares : WeightSolver::Multilevel;
    o.forest.trees = int(args.num("--trees", o.forest.trees));
    o.forest.max_depth = int(args.num("--depth", o.forest.max_depth));
    o.forest.min_leaf = int(args.num("--min-leaf", o.forest.min_leaf));
    o.forest.templates = int(args.num("--templates", o.forest.templates));
    o.forest.thresholds = int(args.num("--thresholds", o.forest.thresholds));
    o.seed = std::uint64_t(args.num("--seed", double(o.seed)));
    o.occlusion = args.num("--occlusion", o.occlusion);
    o.background_patches = int(args.num("--background-patches", o.background_patches));
    o.forest.class_split_probability = args.num("--class-split", o.forest.class_split_probability);
    o.clutter_scales = args.list("--clutter-scales", o.clutter_scales);
    if (args.has("--occluder-meshes")) {
      std::stringstream names(args.str("--occluder-meshes", ""));
      for (std::string path; std::getline(names, path, ',');)
        if (!path.empty()) {
          o.occluder_meshes.push_back(loadMesh(path, unit));
          o.occluder_meshes.back().name = std::filesystem::path(path).stem().string();
        }
    }
    o.forest.seed = o.seed;
    o.forest.threads = int(args.num("--threads", 0));
    for (double r : o.views.radii)
      if (r > 20)
        throw std::invalid_argument("--radii are metres: " + std::to_string(r) + " m is not a plausible distance");
    if (args.has("--view-cone")) {
      const auto c = args.list("--view-cone", {});
      if (c.size() != 4)
        throw std::invalid_argument("--view-cone takes AXIS_X,AXIS_Y,AXIS_Z,DEG");
      o.view_cone_axis = Eigen::Vector3d(c[0], c[1], c[2]);
      o.view_cone_deg = c[3];
      if (!(o.view_cone_axis.norm() > 0) || !(c[3] > 0 && c[3] <= 180))
        throw std::invalid_argument("--view-cone: the axis must be non-zero and DEG in (0, 180]");
    }

    if (from_cloud)
      std::printf("hocp_train: '%s', point cloud of %zu points (spacing %.2f mm), diameter %.1f mm\n",
                  model_path.c_str(), cloud.points.size(), cloud.spacing * 1e3, cloud.diameter() * 1e3);
    else
      std::printf("hocp_train: '%s', %zu triangles, diameter %.1f mm\n", model_path.c_str(), mesh.triangles.size(),
                  mesh.diameter() * 1e3);
    const auto t0 = StageClock::now();
    std::size_t last_pct = 1000, last_nodes = 0;
    IhfTrainingStats stats;
    const IhfProgress report = [&](const std::string& stage, std::size_t done, std::size_t total,
                                   const std::string& detail) {
      const double t = secondsSince(t0);
      if (stage == "views") {
        const std::size_t pct = 100 * done / std::max<std::size_t>(1, total);
        if (pct / 5 == last_pct / 5 && done != total)
          return;
        last_pct = pct;
        const double eta = done ? t / done * (total - done) : 0;
        std::printf("[%6.1f s] views %zu/%zu, %s (ETA %.0f s)\n", t, done, total, detail.c_str(), eta);
      }
      else {
        if (done < last_nodes + 2000)
          return;
        last_nodes = done;
        std::printf("[%6.1f s] trees: %zu nodes; %s\n", t, done, detail.c_str());
      }
      std::fflush(stdout);
    };
    const auto model = from_cloud ? trainIhf(cloud, o, report, &stats) : trainIhf(mesh, o, report, &stats);
    model->save(out);
    const double total = secondsSince(t0);
    std::size_t leaves = 0, votes = 0, nodes = 0;
    for (const auto& t : model->forest.trees()) {
      nodes += t.nodes.size();
      leaves += t.leaves.size();
      for (const auto& l : t.leaves)
        votes += l.votes.size();
    }
    std::printf("wrote '%s' (%.1f MB): %zu views, %zu patches, %zu nodes, %zu leaves, %zu votes;\n"
                "views %.1f s, trees %.1f s, total %.1f s\n",
                out.c_str(), std::filesystem::file_size(out) / 1e6, stats.views, stats.patches, nodes, leaves,
                votes, stats.seconds_views, stats.seconds_trees, total);
    if (o.clutteredViews())
      std::printf("clutter: %zu cluttered views (clutter in front hid %.0f%% of the silhouette on average), "
                  "%zu background patches\n",
                  stats.cluttered_views, 100 * stats.mean_hidden, stats.background_patches);
  }
  catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "hocp_train: %s\n%s", e.what(), kUsage);
    return 2;
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "hocp_train: %s\n", e.what());
    return 1;
  }
  return 0;
}
