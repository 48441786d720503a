// hocp_train: trains an iterative Hough forest for one mesh (or point-cloud model) and
// writes it as a .ihf file.
#include "cli.h"
#include "inputs.h"

#include <hocp/registration/ihf.h>
#include <hocp/core/stopwatch.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <unistd.h>

namespace {

void declareFlags(hocp::cli::CommandLine& cl)
{
  cl.section("input and output")
      .text("model", "MESH", "the object's mesh (.ply, .obj, .stl)")
      .text("cloud-model", "CLOUD",
            "train from a point cloud (a scan, .pcd or .ply) instead of a mesh "
            "(doc/cloud_models.md)")
      .text("units", "mm|m|auto", "lengths in the model file (default auto: > 10 units across = mm)")
      .text("out", "FOREST.ihf", "the forest file written")
      .flag("overwrite", "replace an existing output file (the output's folder must exist and be "
                         "writable; this is checked before training)")
      .text("preset", "quick|default|paper",
            "the configuration the other flags start from (default: default). "
            "quick: trains in well under a minute (N 48, d 128, 3 scales, rolls -30..30, one distance, "
            "the first of --radii or 0.75 m; the demo's and the tests' forest); default: the library's "
            "defaults (g 1/3, fixed window, 679 views); paper: the defaults with the paper's g 1/2 and "
            "window")
      .section("views")
      .integer("level", "L", "view-sphere subdivisions 0..3 (default 2: 162 directions)")
      .numbers("elevation", "MIN,MAX", "degrees above the model's x-y plane (default -10,90)")
      .numbers("rolls", "A,B,...", "in-plane rotations, degrees (default -45,-30,...,45)")
      .numbers("radii", "R,...", "camera distances in metres (default 0.75)")
      .numbers("view-cone", "X,Y,Z,DEG",
               "only views within DEG degrees of the direction X,Y,Z (model frame, from the object to "
               "the camera), e.g. the side a partial scan was taken from; widen --elevation if it "
               "excludes them")
      .section("descriptor")
      .numbers("scales", "S,...", "scale-space factors s_i (default 1,1.19,1.41,1.68,2)")
      .integer("patches", "N", "patches per view and scale (default 100)")
      .integer("N", "N", "IBS resolution (default 100)")
      .number("g", "G", "patch size (default 0.3333)")
      .integer("d", "D", "HoCP size (default 256)")
      .text("window", hocp::choiceNames<hocp::WindowMode>("|"), "patch window (default fixed: w = g N)")
      .text("r-max", hocp::choiceNames<hocp::RMaxMode>("|"),
            "outer shell radius (default fixed: w / sqrt 2; farthest: each patch's farthest member, the paper's)")
      .number("max-abs-weight", "T", "leave out control points with |w| > T (cells; fits IBS weights)")
      .text("solver", hocp::choiceNames<hocp::WeightSolver>("|"),
            "weight solver when weights are needed (default multilevel; fast and exact are the older names)")
      .section("forest")
      .integer("trees", "T", "trees (default 3)")
      .integer("tree-depth", "D", "maximum tree depth (default 25)")
      .renamed("depth", "--depth is a depth image in every tool; the tree depth is --tree-depth")
      .integer("min-leaf", "M", "a node with at most M samples is a leaf (default 15)")
      .integer("templates", "K", "template patches tried per split (default 20)")
      .integer("thresholds", "T", "thresholds tried per template (default 15)")
      .number("class-split", "P", "chance a node with both classes splits by class (default 0.5)")
      .integer("seed", "S", "patch sampling and forest seed (same seed = same forest for any thread count)")
      .integer("threads", "T", "training threads (default 0: every core)")
      .section("clutter (issue 15)")
      .number("occlusion", "F",
              "also train on a cluttered copy of every view: on a table, beside solids, an occluder "
              "hiding up to F (0..0.95) of the silhouette, Kinect noise, cropped by a coarse box "
              "(default 0: the object alone)")
      .integer("background-patches", "N",
               "patches on clutter per cluttered view and scale, labelled "
               "background: the forest learns a foreground probability (default 0)")
      .numbers("clutter-scales", "S,...", "scales the cluttered copies are normalised at (default 1)")
      .text("occluder-meshes", "A,B,...",
            "other objects (same --units) that occlude half of the cluttered copies instead of the box");
}

hocp::IhfTrainingOptions presetOptions(const hocp::cli::CommandLine& args)
{
  try {
    return hocp::IhfTrainingOptions::preset(args.str("preset", "default"), args.list("radii", {0.75}).front());
  }
  catch (const std::invalid_argument& e) {
    throw hocp::cli::UsageError(std::string("--") + e.what());
  }
}

/** Progress lines with the share done and an ETA, at most one per 5% of a stage. */
class ProgressPrinter {
public:
  void operator()(const std::string& stage, std::size_t done, std::size_t total, const std::string& detail)
  {
    if (stage != stage_) {
      stage_ = stage;
      stage_start_ = hocp::StageClock::now();
      last_step_ = -1;
    }
    const int step = int(20 * done / std::max<std::size_t>(1, total));
    if (step == last_step_ && done != total)
      return;
    last_step_ = step;
    const double t = hocp::secondsSince(stage_start_);
    const double eta = done ? t / double(done) * double(total - done) : 0;
    std::printf("[%6.1f s] %s %zu/%zu (%.0f%%), %s (ETA %.0f s)\n", hocp::secondsSince(start_), stage.c_str(), done,
                total, 100.0 * double(done) / double(std::max<std::size_t>(1, total)), detail.c_str(), eta);
    std::fflush(stdout);
  }

private:
  std::string stage_;
  hocp::StageClock::time_point start_ = hocp::StageClock::now(), stage_start_ = start_;
  int last_step_ = -1;
};

// A descriptor choice given by its name (the .ihf header's); `fallback` when not given.
template <typename E>
E choiceFlag(const hocp::cli::CommandLine& args, const char* flag, E fallback)
{
  if (!args.has(flag))
    return fallback;
  try {
    return hocp::choiceNamed<E>(args.str(flag), flag);
  }
  catch (const hocp::Error& e) { // a usage error, as every other bad flag value
    throw std::invalid_argument(e.what());
  }
}

int train(int argc, char** argv)
{
  using namespace hocp;
  cli::CommandLine args("hocp_train", "usage: hocp_train --model MESH --out FOREST.ihf [options]\n"
                                      "       hocp_train --cloud-model CLOUD.pcd|ply --out FOREST.ihf [options]\n"
                                      "Trains an iterative Hough forest for one object from rendered views of it.");
  declareFlags(args);
  if (!args.parse(argc, argv))
    return 0;
  {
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

    IhfTrainingOptions o = presetOptions(args);
    o.views.level = int(args.integer("--level", o.views.level));
    const auto elev = args.list("--elevation", {o.views.min_elevation_deg, o.views.max_elevation_deg});
    if (elev.size() != 2)
      throw std::invalid_argument("--elevation takes MIN,MAX");
    o.views.min_elevation_deg = elev[0];
    o.views.max_elevation_deg = elev[1];
    o.views.rolls_deg = args.list("--rolls", o.views.rolls_deg);
    o.views.radii = args.list("--radii", o.views.radii);
    o.scales = args.list("--scales", o.scales);
    o.patches_per_view = int(args.integer("--patches", o.patches_per_view));
    o.N = int(args.integer("--N", o.N));
    o.hocp.g = args.num("--g", o.hocp.g);
    o.hocp.d = int(args.integer("--d", o.hocp.d));
    o.hocp.window = choiceFlag(args, "--window", o.hocp.window);
    o.hocp.r_max = choiceFlag(args, "--r-max", o.hocp.r_max);
    if (args.has("--max-abs-weight"))
      o.hocp.max_abs_weight = float(args.num("--max-abs-weight", 0));
    o.hocp.solver = choiceFlag(args, "--solver", o.hocp.solver);
    o.forest.trees = int(args.integer("--trees", o.forest.trees));
    o.forest.max_depth = int(args.integer("--tree-depth", o.forest.max_depth));
    o.forest.min_leaf = int(args.integer("--min-leaf", o.forest.min_leaf));
    o.forest.templates = int(args.integer("--templates", o.forest.templates));
    o.forest.thresholds = int(args.integer("--thresholds", o.forest.thresholds));
    if (args.integer("--seed", 0) < 0 || args.integer("--threads", 0) < 0)
      throw std::invalid_argument("--seed and --threads must be >= 0");
    o.seed = std::uint64_t(args.integer("--seed", (long long)(o.seed)));
    o.occlusion = args.num("--occlusion", o.occlusion);
    o.background_patches = int(args.integer("--background-patches", o.background_patches));
    o.forest.class_split_probability = args.num("--class-split", o.forest.class_split_probability);
    o.clutter_scales = args.list("--clutter-scales", o.clutter_scales);
    if (args.has("--occluder-meshes")) {
      for (const std::string& path : cli::splitList(args.str("--occluder-meshes"))) {
        o.occluder_meshes.push_back(loadMesh(path, unit));
        o.occluder_meshes.back().name = std::filesystem::path(path).stem().string();
      }
    }
    o.forest.seed = o.seed;
    o.forest.threads = int(args.integer("--threads", 0));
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
    IhfTrainingStats stats;
    const IhfProgress report = ProgressPrinter();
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
                out.c_str(), std::filesystem::file_size(out) / 1e6, stats.views, stats.patches, nodes, leaves, votes,
                stats.seconds_views, stats.seconds_trees, total);
    if (o.clutteredViews())
      std::printf("clutter: %zu cluttered views (clutter in front hid %.0f%% of the silhouette on average), "
                  "%zu background patches\n",
                  stats.cluttered_views, 100 * stats.mean_hidden, stats.background_patches);
  }
  return 0;
}

} // namespace

int main(int argc, char** argv)
{
  return hocp::cli::run("hocp_train", [&] { return train(argc, argv); });
}
