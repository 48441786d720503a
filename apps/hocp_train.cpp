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

// The flags of the training options' field table whose header key starts with `prefix`
// (or is it), with the library's default in their help.
void declareTableFlags(hocp::cli::CommandLine& cl, const std::string& prefix)
{
  const hocp::IhfTrainingOptions defaults;
  for (const auto& f : hocp::trainingOptionFields())
    if (!f.flag.empty() && f.key.rfind(prefix, 0) == 0 && (prefix.back() == '/' || f.key == prefix))
      cl.text(f.flag, f.value_name, f.help + " (default " + hocp::trainingOptionText(defaults, f.key) + ")");
}

// Sets every training option whose flag is given (after the preset).
void applyTableFlags(const hocp::cli::CommandLine& args, hocp::IhfTrainingOptions& o)
{
  for (const auto& f : hocp::trainingOptionFields())
    if (!f.flag.empty() && args.has("--" + f.flag)) {
      try {
        hocp::setTrainingOption(o, f.key, args.str("--" + f.flag), "--" + f.flag);
      }
      catch (const hocp::Error& e) { // a usage error, as every other bad flag value
        throw std::invalid_argument(e.what());
      }
    }
}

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
      .numbers("elevation", "MIN,MAX", "degrees above the model's x-y plane (default -10,90)");
  declareTableFlags(cl, "views/");
  cl.numbers("view-cone", "X,Y,Z,DEG",
             "only views within DEG degrees of the direction X,Y,Z (model frame, from the object to "
             "the camera), e.g. the side a partial scan was taken from; widen --elevation if it "
             "excludes them")
      .section("descriptor");
  declareTableFlags(cl, "scales");
  declareTableFlags(cl, "patches_per_view");
  declareTableFlags(cl, "N");
  declareTableFlags(cl, "hocp/");
  cl.number("max-abs-weight", "T", "leave out control points with |w| > T (cells; fits IBS weights)").section("forest");
  declareTableFlags(cl, "forest/");
  declareTableFlags(cl, "seed");
  cl.integer("threads", "T", "training threads (default 0: every core)")
      .renamed("depth", "--depth is a depth image in every tool; the tree depth is --tree-depth")
      .section("clutter (issue 15)");
  declareTableFlags(cl, "clutter/");
  cl.text("occluder-meshes", "A,B,...",
          "other objects (same --units) that occlude half of the cluttered copies instead of the box");
}

hocp::IhfTrainingOptions presetOptions(const hocp::cli::CommandLine& args)
{
  double distance = 0.75; // quick's distance: the first of --radii
  if (args.has("--radii")) {
    hocp::IhfTrainingOptions given;
    try {
      hocp::setTrainingOption(given, "views/radii_m", args.str("--radii"), "--radii");
    }
    catch (const hocp::Error& e) {
      throw std::invalid_argument(e.what());
    }
    distance = given.views.radii.front();
  }
  try {
    return hocp::IhfTrainingOptions::preset(args.str("preset", "default"), distance);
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
    applyTableFlags(args, o);
    const auto elev = args.list("--elevation", {o.views.min_elevation_deg, o.views.max_elevation_deg});
    if (elev.size() != 2)
      throw std::invalid_argument("--elevation takes MIN,MAX");
    o.views.min_elevation_deg = elev[0];
    o.views.max_elevation_deg = elev[1];
    if (args.has("--max-abs-weight"))
      o.hocp.max_abs_weight = float(args.num("--max-abs-weight", 0));
    if (args.integer("--threads", 0) < 0)
      throw std::invalid_argument("--threads must be >= 0");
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
