#include <hocp/registration/ihf_training.h>

#include <hocp/render/rasterizer.h>
#include <hocp/core/stopwatch.h>

#include <hocp/registration/cluttered_views.h>
#include "patches_to_store.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

namespace hocp {

ViewSphereOptions IhfTrainingOptions::defaultViews()
{
  ViewSphereOptions v;
  v.level = 2;
  v.min_elevation_deg = -10;
  v.max_elevation_deg = 90;
  v.rolls_deg = {-45, -30, -15, 0, 15, 30, 45};
  v.radii = {0.75};
  return v;
}

HoCPOptions IhfTrainingOptions::defaultHoCP()
{
  HoCPOptions h;
  h.g = 1.0 / 3.0;
  h.window = WindowMode::Fixed;
  return h;
}

IhfTrainingOptions IhfTrainingOptions::quick(double distance)
{
  IhfTrainingOptions o;
  o.hocp.g = 0.5;
  o.hocp.window = WindowMode::PaperLiteral;
  o.views.level = 2;
  o.views.min_elevation_deg = 10;
  o.views.rolls_deg = {-30, -15, 0, 15, 30};
  o.views.radii = {distance};
  o.scales = {1.0, 1.41, 2.0};
  o.patches_per_view = 40;
  o.N = 48;
  o.hocp.d = 128;
  o.forest.max_depth = 18;
  o.forest.min_leaf = 8;
  o.forest.templates = 12;
  o.forest.thresholds = 10;
  return o;
}

IhfTrainingOptions IhfTrainingOptions::paper()
{
  IhfTrainingOptions o;
  const HoCPOptions paper_hocp;
  o.hocp.g = paper_hocp.g;
  o.hocp.window = paper_hocp.window;
  return o;
}

IhfTrainingOptions IhfTrainingOptions::preset(const std::string& name, double distance)
{
  if (name == "quick")
    return quick(distance);
  if (name == "default")
    return {};
  if (name == "paper")
    return paper();
  throw std::invalid_argument("preset must be quick, default or paper, not '" + name + "'");
}

void IhfTrainingOptions::validate() const
{
  if (scales.empty())
    throw Error("IHF training: no scales");
  for (double s : scales)
    if (!(s >= 1.0) || !std::isfinite(s))
      throw Error("IHF training: scales must be >= 1 (got " + std::to_string(s) + ")");
  if (patches_per_view < 1)
    throw Error("IHF training: patches_per_view must be >= 1");
  if (N < 4 || N > 400)
    throw Error("IHF training: N = " + std::to_string(N) + " is outside 4..400");
  if (grid < 1 || grid > 64)
    throw Error("IHF training: grid must be 1..64");
  hocp.validate();
  detail::refuseUnstorableDescriptor(hocp, "IHF training");
  camera.validate();
  if (!(view_cone_deg > 0 && view_cone_deg <= 180))
    throw Error("IHF training: the view cone's half-angle must be in (0, 180] degrees (got " +
                std::to_string(view_cone_deg) + ")");
  if (!(occlusion >= 0 && occlusion <= 0.95))
    throw Error("IHF training: occlusion is the largest share of the silhouette an occluder hides, in [0, 0.95] (got " +
                std::to_string(occlusion) + ")");
  if (clutteredViews()) {
    if (clutter_scales.empty())
      throw Error("IHF training: no clutter_scales (the scales cluttered views are normalised at)");
    for (double s : clutter_scales)
      if (!(s >= 1.0) || !std::isfinite(s))
        throw Error("IHF training: clutter_scales must be >= 1 (got " + std::to_string(s) + ")");
  }
  if (!occluder_meshes.empty() && !clutteredViews())
    throw Error("IHF training: occluder meshes are only used by cluttered views: set occlusion or background_patches");
  if (background_patches < 0)
    throw Error("IHF training: background_patches must be >= 0");
  if (!(forest.class_split_probability >= 0 && forest.class_split_probability <= 1))
    throw Error("IHF training: class_split_probability must be in [0, 1]");
  if (!view_cone_axis.allFinite() || !(view_cone_axis.norm() > 0))
    throw Error("IHF training: the view cone's axis must be a finite, non-zero direction");
}

std::unique_ptr<ObjectRenderer> IhfModel::renderer(const Intrinsics& K) const
{
  if (fromCloud())
    return std::make_unique<CloudRenderer>(cloud, K);
  return std::make_unique<MeshObjectRenderer>(mesh, K);
}

namespace {

// How a library user fixes a model in the wrong unit (checkModelSize()).
const char* const kMetresHint = "lengths must be metres: load the file with LengthUnit::Metres";
const char* const kMillimetresHint = "lengths must be metres: load the file with LengthUnit::Millimetres";

// The patches of one view at each of `scales`, appended to `set`. `pts` are the
// box's organized points. Without labels every patch is the object's; with them (a
// cluttered view), patches centred on kClutter pixels are background, at most
// `background` of them per scale beside o.patches_per_view object patches.
struct ViewSampler {
  const IhfTrainingOptions& o;
  HoCPComputer& computer;
  HoCPExtractor& bins;
  std::mt19937_64& rng;
  ml::TrainingSet& set;
  std::size_t background_added = 0;
  std::vector<int> ids, kept, object, clutter;
  detail::PatchPacker packer;

  void sample(const std::vector<Eigen::Vector3f>& pts, const Box& box, const std::vector<double>& scales,
              const LabelImage* labels, int background, const Eigen::Vector3f& centre_cam, const Eigen::Quaternionf& q)
  {
    auto isObject = [&](int input) {
      return !labels || (*labels)(box.x + input % box.width, box.y + input / box.width) == kObject;
    };
    for (double s : scales) {
      computer.normalization.scale = s;
      try {
        computer.prepare(PointsView::of(pts, box.width, box.height));
      }
      catch (const Error&) {
        continue; // a degenerate view (e.g. seen edge-on): nothing to learn from it
      }
      // Random patch centres among the kept points.
      kept = computer.cloud().source;
      std::shuffle(kept.begin(), kept.end(), rng);
      if (!labels) {
        if (int(kept.size()) > o.patches_per_view)
          kept.resize(o.patches_per_view);
      }
      else {
        object.clear();
        clutter.clear();
        for (int input : kept) {
          if (isObject(input)) {
            if (int(object.size()) < o.patches_per_view)
              object.push_back(input);
          }
          else if (int(clutter.size()) < background) {
            clutter.push_back(input);
          }
        }
        kept = object;
        kept.insert(kept.end(), clutter.begin(), clutter.end());
      }
      if (kept.empty())
        continue;
      computer.computePrepared(kept);
      packer.add(computer.patches(), bins, o.N, set.patches, ids);
      for (std::size_t i = 0; i < ids.size(); ++i) {
        if (ids[i] < 0)
          continue;
        const int input = computer.centreInputs()[i];
        const bool fg = isObject(input);
        set.offsets.push_back(fg ? Eigen::Vector3f(centre_cam - pts[input]) : Eigen::Vector3f::Zero());
        set.rotations.push_back(fg ? q : Eigen::Quaternionf::Identity());
        set.foreground.push_back(fg);
        background_added += !fg;
      }
    }
  }
};

// Everything after the object is known: views, patches, trees. `model` holds the object
// (mesh or cloud) and its info; its renderer draws the views.
void trainFromViews(IhfModel& model, const IhfTrainingOptions& o, const IhfProgress& progress, IhfTrainingStats* stats,
                    StageClock::time_point t0)
{
  const std::string& name = model.info.name;
  ViewSphereOptions vo = o.views;
  vo.centre = model.info.centre;
  std::vector<ViewPose> views = sampleViewSphere(vo);
  if (views.empty())
    throw Error("IHF training: the view sphere options give no views");
  if (o.view_cone_deg < 180) {
    const Eigen::Vector3d axis = o.view_cone_axis.normalized();
    const double cos_max = std::cos(o.view_cone_deg * M_PI / 180.0);
    views.erase(
        std::remove_if(views.begin(), views.end(), [&](const ViewPose& v) { return v.direction.dot(axis) < cos_max; }),
        views.end());
    if (views.empty())
      throw Error("IHF training: no view of the sphere lies within " + std::to_string(o.view_cone_deg) +
                  " degrees of the view cone's axis (widen the cone, the elevation range or the level)");
  }

  for (const Mesh& m : o.occluder_meshes)
    if (countValidTriangles(m) == 0)
      throw Error("IHF training: occluder mesh '" + m.name + "' has no usable triangles");
  const std::unique_ptr<ObjectRenderer> renderer = model.renderer(o.camera);

  HoCPComputer computer;
  computer.normalization.N = o.N;
  computer.normalization.phi = model.info.diameter;
  computer.hocp = o.hocp;
  computer.hocp.keep_members = true;
  HoCPExtractor bins(computer.hocp);

  ml::TrainingSet set{ml::PatchStore(o.hocp.d, o.grid), {}, {}, {}};
  std::mt19937_64 rng(o.seed);
  ViewSampler sampler{o, computer, bins, rng, set, 0, {}, {}, {}, {}, {}};
  ClutterSpec clutter;
  clutter.diameter = model.info.diameter;
  clutter.centre = model.info.centre;
  clutter.floor_z = double(model.fromCloud() ? model.cloud.bounds().min().z() : model.mesh.bounds().min().z());
  clutter.max_hidden = o.occlusion;
  clutter.occluder_meshes = &o.occluder_meshes;
  std::size_t cluttered = 0;
  double hidden = 0;
  DepthImage depth;
  LabelImage labels;
  ClutteredView view;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const Pose& T = views[v].object_to_camera;
    const Eigen::Vector3f centre_cam = (T * model.info.centre).cast<float>();
    const Eigen::Quaternionf q(T.linear().cast<float>());
    renderer->render(T, depth, &labels);
    const Box box = labelBox(labels, 1);
    if (!box.empty()) {
      computer.normalization.depth_gate = false; // the view holds only the object
      sampler.sample(depthToPoints(depth, o.camera, box), box, o.scales, nullptr, 0, centre_cam, q);
    }
    // Its cluttered copy, seeded by the forest's seed and the view.
    if (o.clutteredViews() &&
        renderClutteredView(*renderer, T, o.camera, clutter, o.seed * 0x9E3779B97F4A7C15ull + v, view)) {
      computer.normalization.depth_gate = true; // as a test crop is normalised
      sampler.sample(depthToPoints(view.depth, o.camera, view.box), view.box, o.clutter_scales, &view.labels,
                     o.background_patches, centre_cam, q);
      ++cluttered;
      hidden += view.hidden;
    }
    if (progress)
      progress("views", v + 1, views.size(), std::to_string(set.patches.size()) + " patches");
  }
  if (set.patches.size() - sampler.background_added < 2)
    throw Error("IHF training: the views of '" + name + "' gave no usable patches");
  const auto t1 = StageClock::now();

  ml::ForestOptions fo = o.forest;
  fo.offset_reg = std::pow(0.01 * model.info.diameter, 2);
  fo.rotation_reg = std::pow(M_PI / 180.0, 2);
  model.options.forest = fo;
  std::vector<ml::TreeProgress> trees(std::size_t(fo.trees));
  model.forest.train(set, fo, [&](const ml::TreeProgress& p) {
    if (!progress)
      return;
    trees[std::size_t(p.tree)] = p;
    std::size_t settled = 0, nodes = 0;
    for (const auto& t : trees) {
      settled += t.settled;
      nodes += t.nodes;
    }
    // Every tree draws the same number of samples; a tree that has not reported yet has p's.
    progress("trees", settled, p.samples * trees.size(),
             std::to_string(nodes) + " nodes; tree " + std::to_string(p.tree) + " at depth " + std::to_string(p.depth));
  });
  const auto t2 = StageClock::now();
  if (stats) {
    stats->views = views.size();
    stats->patches = set.patches.size();
    stats->cluttered_views = cluttered;
    stats->background_patches = sampler.background_added;
    stats->mean_hidden = cluttered ? hidden / double(cluttered) : 0.0;
    stats->seconds_views = std::chrono::duration<double>(t1 - t0).count();
    stats->seconds_trees = std::chrono::duration<double>(t2 - t1).count();
  }
}

} // namespace

std::shared_ptr<IhfModel> trainIhf(const Mesh& mesh, const IhfTrainingOptions& o, const IhfProgress& progress,
                                   IhfTrainingStats* stats)
{
  o.validate();
  if (countValidTriangles(mesh) == 0)
    throw Error("IHF training: mesh '" + mesh.name + "' has no usable triangles");
  const auto t0 = StageClock::now();
  auto model = std::make_shared<IhfModel>();
  model->options = o;
  model->mesh = mesh;
  model->info.name = mesh.name;
  model->info.diameter = mesh.diameter();
  model->info.centre = mesh.bounds().center().cast<double>();
  checkModelSize(model->info.diameter, "IHF training: mesh '" + mesh.name + "'", kMetresHint, kMillimetresHint);
  trainFromViews(*model, o, progress, stats, t0);
  return model;
}

std::shared_ptr<IhfModel> trainIhf(const PointCloudModel& cloud, const IhfTrainingOptions& o,
                                   const IhfProgress& progress, IhfTrainingStats* stats)
{
  o.validate();
  cloud.validate(); // too few or non-finite points, no spacing
  const auto t0 = StageClock::now();
  auto model = std::make_shared<IhfModel>();
  model->options = o;
  model->cloud = cloud;
  model->info.name = cloud.name;
  model->info.diameter = cloud.diameter();
  model->info.centre = cloud.bounds().center().cast<double>();
  checkModelSize(model->info.diameter, "IHF training: point cloud '" + cloud.name + "'", kMetresHint, kMillimetresHint);
  trainFromViews(*model, o, progress, stats, t0);
  return model;
}

} // namespace hocp
