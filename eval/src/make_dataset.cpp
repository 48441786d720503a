#include <hocp/eval/make_dataset.h>
#include <hocp/core/stopwatch.h>
#include <hocp/eval/targets.h>
#include <hocp/core/atomic_file.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

namespace hocp::dataset {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

bool contains(const std::vector<int>& v, int x) { return std::find(v.begin(), v.end(), x) != v.end(); }

std::string name6(int id)
{
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", id);
  return buf;
}

bool isNonEmptyDir(const fs::path& p)
{
  return fs::is_directory(p) && fs::directory_iterator(p) != fs::directory_iterator();
}

void linkTo(const fs::path& link, const fs::path& target)
{
  std::error_code ec;
  if (fs::is_symlink(link) || fs::exists(link))
    fs::remove(link, ec);
  fs::create_symlink(fs::weakly_canonical(fs::absolute(target)), link, ec);
  if (ec)
    throw Error("cannot create the link '" + link.string() + "' -> '" + target.string() + "': " + ec.message());
}

} // namespace

std::uint64_t frameSeed(std::uint64_t seed, int scene_id, int im_id, int stream)
{
  using eval::splitmix64;
  return splitmix64(splitmix64(splitmix64(seed) ^ std::uint64_t(scene_id)) ^ (std::uint64_t(im_id) << 8) ^
                    std::uint64_t(stream));
}

MeshMap loadModels(const std::string& models_dir, const std::vector<int>& obj_ids)
{
  MeshMap out;
  // The unit is forced to millimetres (BOP's): the diameters in models_info.json catch a
  // model stored in another unit.
  const std::string info_path = models_dir + "/models_info.json";
  std::map<int, bop::ObjectInfo> info;
  if (fs::exists(info_path))
    info = bop::readModelsInfo(info_path);
  for (int id : obj_ids) {
    if (out.count(id))
      continue;
    const std::string path = bop::modelPath(models_dir, id);
    if (!fs::exists(path))
      throw Error("object " + std::to_string(id) + " has no model: '" + path + "' does not exist");
    auto m = std::make_shared<Mesh>(loadMesh(path, LengthUnit::Millimetres));
    if (!info.empty()) {
      const auto it = info.find(id);
      if (it == info.end())
        throw Error("object " + std::to_string(id) + " is not in " + info_path);
      bop::checkModelDiameter(path, m->diameter(), info_path, it->second.diameter);
    }
    m->name = "obj_" + name6(id);
    out[id] = m;
  }
  return out;
}

bop::GtInfo toGtInfo(const InstanceStats& s)
{
  bop::GtInfo g;
  g.bbox_obj = s.bbox_obj;
  g.bbox_visib = s.bbox_visib;
  g.px_count_all = s.px_count_all;
  g.px_count_valid = s.px_count_valid;
  g.px_count_visib = s.px_count_visib;
  g.visib_fract = s.visib_fract;
  return g;
}

FrameResult renderBopFrame(const bop::Frame& frame, int scene_id, const MeshMap& meshes, const MakeDatasetOptions& o,
                           const std::vector<bool>& keep)
{
  FrameResult r;
  std::vector<SceneObject> all;
  for (const auto& g : frame.gt) {
    auto it = meshes.find(g.obj_id);
    if (it == meshes.end())
      throw Error("no model loaded for object " + std::to_string(g.obj_id));
    all.push_back({g.obj_id, it->second.get(), g.pose});
  }
  ComposedScene& sc = r.scene;
  const bool need_plane = o.scene.table || o.scene.distractors.count > 0;
  if (need_plane && !all.empty()) {
    sc.table = fitTablePlane(all, o.scene.table_fit);
    if (o.scene.table) {
      sc.has_table = true;
      sc.table_mesh = makeTableMesh(sc.table, o.scene.table_size);
    }
    sc.table_cutout_depth = o.scene.table_cutout_depth;
    DistractorOptions d = o.scene.distractors;
    d.seed = frameSeed(o.seed, scene_id, frame.im_id, 0);
    // Distractors avoid every annotated object, kept or not.
    sc.distractors = placeDistractors(all, sc.table, frame.K, d);
  }
  for (std::size_t i = 0; i < all.size(); ++i)
    if (keep.empty() || keep[i]) {
      sc.objects.push_back(all[i]);
      r.instance_index.push_back(int(i));
    }
  KinectV1Options k = o.kinect;
  k.seed = frameSeed(o.seed, scene_id, frame.im_id, 1);
  r.render = renderFrame(sc, frame.K, o.sensor ? &k : nullptr, o.visib_delta);
  return r;
}

std::string datasetConfigJson(const MakeDatasetOptions& o)
{
  const auto& k = o.kinect;
  const auto& s = o.scene;
  json j;
  j["generator"] = "hocp_make_dataset";
  j["src"] = fs::weakly_canonical(fs::absolute(o.src)).string();
  j["split"] = o.split;
  j["scenes"] = o.scenes;
  j["frames"] = o.frames;
  j["objects"] = o.objects;
  j["seed"] = o.seed;
  j["visib_delta_mm"] = o.visib_delta * 1e3;
  j["visibility"] = "BOP toolkit calc_gt_info, visib_mode bop19: visible where the object's "
                    "own render is within visib_delta (distance along the ray) of the scene "
                    "depth, or the scene depth is missing";
  j["pixel_center"] = 0.5;
  j["image_size"] = {o.width, o.height};
  j["table"] = {{"enabled", s.table},
                {"size_m", s.table_size},
                {"cutout_depth_m", s.table_cutout_depth},
                {"up_axis", s.table_fit.up_axis},
                {"max_axis_deviation_deg", s.table_fit.max_axis_deviation_deg},
                {"min_height_tolerance_m", s.table_fit.min_height_tolerance},
                {"max_height_tolerance_m", s.table_fit.max_height_tolerance},
                {"max_refine_deg", s.table_fit.max_refine_deg},
                {"min_spread_m", s.table_fit.min_spread},
                {"height_quantile", s.table_fit.height_quantile}};
  const auto& d = s.distractors;
  j["distractors"] = {{"count", d.count},
                      {"min_size_m", d.min_size},
                      {"max_size_m", d.max_size},
                      {"clearance_m", d.clearance},
                      {"side_margin_m", d.side_margin},
                      {"behind_margin_m", d.behind_margin},
                      {"max_attempts", d.max_attempts}};
  j["sensor"] = {{"enabled", o.sensor},
                 {"model", "Kinect v1"},
                 {"projector_shadow", k.projector_shadow},
                 {"baseline_m", k.baseline},
                 {"shadow_tolerance_px", k.shadow_tolerance_px},
                 {"grazing_dropout", k.grazing_dropout},
                 {"grazing_start_deg", k.grazing_start_deg},
                 {"grazing_full_deg", k.grazing_full_deg},
                 {"normal_step_px", k.normal_step_px},
                 {"lateral_jitter", k.lateral_jitter},
                 {"lateral_sigma_px", k.lateral_sigma_px},
                 {"edge_jump", k.edge_jump},
                 {"axial_noise", k.axial_noise},
                 {"noise_sigma0_m", k.noise_sigma0},
                 {"noise_sigma2_m_per_m2", k.noise_sigma2},
                 {"noise_z0_m", k.noise_z0},
                 {"quantisation", k.quantisation},
                 {"quantisation_coefficient_per_m", k.quantisation_coefficient},
                 {"range_limits", k.range_limits},
                 {"min_depth_m", k.min_depth},
                 {"max_depth_m", k.max_depth},
                 {"random_dropout", k.random_dropout},
                 {"dropout_probability", k.dropout_probability}};
  return j.dump(2) + "\n";
}

MakeDatasetOptions readDatasetConfig(const std::string& path)
{
  std::ifstream in(path);
  if (!in)
    throw Error("cannot open '" + path + "'");
  json j;
  try {
    in >> j;
  }
  catch (const std::exception& e) {
    throw Error("'" + path + "' is not valid JSON: " + e.what());
  }
  MakeDatasetOptions o;
  try {
    o.src = j.at("src").get<std::string>();
    o.split = j.value("split", o.split);
    o.scenes = j.value("scenes", o.scenes);
    o.frames = j.value("frames", o.frames);
    o.objects = j.value("objects", o.objects);
    o.seed = j.value("seed", o.seed);
    o.visib_delta = j.value("visib_delta_mm", o.visib_delta * 1e3) * 1e-3;
    const json& t = j.at("table");
    auto& s = o.scene;
    s.table = t.value("enabled", s.table);
    s.table_size = t.value("size_m", s.table_size);
    s.table_cutout_depth = t.value("cutout_depth_m", s.table_cutout_depth);
    s.table_fit.up_axis = t.value("up_axis", s.table_fit.up_axis);
    s.table_fit.max_axis_deviation_deg = t.value("max_axis_deviation_deg", s.table_fit.max_axis_deviation_deg);
    s.table_fit.min_height_tolerance = t.value("min_height_tolerance_m", s.table_fit.min_height_tolerance);
    s.table_fit.max_height_tolerance = t.value("max_height_tolerance_m", s.table_fit.max_height_tolerance);
    s.table_fit.height_quantile = t.value("height_quantile", s.table_fit.height_quantile);
    s.table_fit.max_refine_deg = t.value("max_refine_deg", s.table_fit.max_refine_deg);
    s.table_fit.min_spread = t.value("min_spread_m", s.table_fit.min_spread);
    const json& d = j.at("distractors");
    auto& D = s.distractors;
    D.count = d.value("count", D.count);
    D.min_size = d.value("min_size_m", D.min_size);
    D.max_size = d.value("max_size_m", D.max_size);
    D.clearance = d.value("clearance_m", D.clearance);
    D.side_margin = d.value("side_margin_m", D.side_margin);
    D.behind_margin = d.value("behind_margin_m", D.behind_margin);
    D.max_attempts = d.value("max_attempts", D.max_attempts);
    const json& k = j.at("sensor");
    auto& K = o.kinect;
    o.sensor = k.value("enabled", o.sensor);
    K.projector_shadow = k.value("projector_shadow", K.projector_shadow);
    K.baseline = k.value("baseline_m", K.baseline);
    K.shadow_tolerance_px = k.value("shadow_tolerance_px", K.shadow_tolerance_px);
    K.grazing_dropout = k.value("grazing_dropout", K.grazing_dropout);
    K.grazing_start_deg = k.value("grazing_start_deg", K.grazing_start_deg);
    K.grazing_full_deg = k.value("grazing_full_deg", K.grazing_full_deg);
    K.normal_step_px = k.value("normal_step_px", K.normal_step_px);
    K.lateral_jitter = k.value("lateral_jitter", K.lateral_jitter);
    K.lateral_sigma_px = k.value("lateral_sigma_px", K.lateral_sigma_px);
    K.edge_jump = k.value("edge_jump", K.edge_jump);
    K.axial_noise = k.value("axial_noise", K.axial_noise);
    K.noise_sigma0 = k.value("noise_sigma0_m", K.noise_sigma0);
    K.noise_sigma2 = k.value("noise_sigma2_m_per_m2", K.noise_sigma2);
    K.noise_z0 = k.value("noise_z0_m", K.noise_z0);
    K.quantisation = k.value("quantisation", K.quantisation);
    K.quantisation_coefficient = k.value("quantisation_coefficient_per_m", K.quantisation_coefficient);
    K.range_limits = k.value("range_limits", K.range_limits);
    K.min_depth = k.value("min_depth_m", K.min_depth);
    K.max_depth = k.value("max_depth_m", K.max_depth);
    K.random_dropout = k.value("random_dropout", K.random_dropout);
    K.dropout_probability = k.value("dropout_probability", K.dropout_probability);
  }
  catch (const json::exception& e) {
    throw Error("'" + path + "': " + e.what());
  }
  return o;
}

MakeDatasetSummary makeDataset(const MakeDatasetOptions& o, const Progress& progress)
{
  const auto t0 = StageClock::now();
  if (o.src.empty() || o.out.empty())
    throw Error("makeDataset: the source and the output folder must be given");
  if (!fs::is_directory(o.src))
    throw Error("source '" + o.src + "' is not a folder");
  const fs::path out = o.out;
  const fs::path models_dir = fs::path(o.src) / "models";
  if (!fs::is_directory(models_dir))
    throw Error("source '" + o.src + "' has no models/ folder");
  o.kinect.validate();
  if (o.threads < 1)
    throw Error("makeDataset: threads must be >= 1");
  if (fs::exists(out) && !fs::is_directory(out))
    throw Error("output '" + out.string() + "' exists and is not a folder");
  if (isNonEmptyDir(out) && !o.overwrite)
    throw Error("output '" + out.string() + "' exists and is not empty (use --overwrite to replace the dataset in it)");
  {
    // Refuse to write into the source.
    std::error_code ec;
    if (fs::exists(out) && fs::equivalent(out, o.src, ec))
      throw Error("the output folder is the source folder");
  }

  // Scenes and frames to render.
  std::vector<bop::Scene> scenes;
  if (o.scenes.empty())
    scenes = bop::readSplit(o.src, o.split);
  else
    for (int id : o.scenes) {
      const fs::path dir = fs::path(o.src) / o.split / name6(id);
      if (!fs::is_directory(dir))
        throw Error("scene " + std::to_string(id) + " not found: '" + dir.string() + "'");
      scenes.push_back(bop::readScene(dir.string(), o.width, o.height));
    }
  struct Job {
    std::size_t scene;
    int im_id;
  };
  std::vector<Job> jobs;
  std::set<int> obj_ids;
  for (std::size_t s = 0; s < scenes.size(); ++s) {
    for (int f : o.frames)
      if (!scenes[s].frames.count(f))
        throw Error("frame " + std::to_string(f) + " is not in scene " + std::to_string(scenes[s].scene_id) + " (" +
                    scenes[s].dir + "/scene_gt.json)");
    for (const auto& [im_id, fr] : scenes[s].frames) {
      if (!o.frames.empty() && !contains(o.frames, im_id))
        continue;
      jobs.push_back({s, im_id});
      for (const auto& g : fr.gt)
        obj_ids.insert(g.obj_id);
    }
  }
  if (jobs.empty())
    throw Error("no frames selected");
  for (int id : o.objects)
    if (!obj_ids.count(id))
      throw Error("object " + std::to_string(id) + " does not occur in the selected frames");
  const std::string info_path = (models_dir / "models_info.json").string();
  if (fs::exists(info_path)) {
    const auto info = bop::readModelsInfo(info_path);
    for (int id : obj_ids)
      if (!info.count(id))
        throw Error("object " + std::to_string(id) + " is not in " + info_path);
  }
  const MeshMap meshes = loadModels(models_dir.string(), std::vector<int>(obj_ids.begin(), obj_ids.end()));

  // Output folders. Scenes are rendered into a staging folder inside `out` (the same file
  // system, so a rename moves them) and swapped in once every frame is written: a failed
  // run leaves the old dataset as it was and no half-written scene under a real name.
  const bool out_existed = fs::exists(out);
  const fs::path staging = out / ".hocp_make_dataset.partial";
  fs::create_directories(out);
  fs::remove_all(staging); // left by a killed run
  struct Cleanup {
    fs::path staging, out;
    bool remove_out = false, done = false;
    ~Cleanup()
    {
      if (done)
        return;
      std::error_code ec;
      fs::remove_all(staging, ec);
      if (remove_out && fs::is_empty(out, ec))
        fs::remove(out, ec);
    }
  } cleanup{staging, out, !out_existed};
  std::vector<bop::Scene> out_scenes(scenes.size());
  for (std::size_t s = 0; s < scenes.size(); ++s) {
    bop::Scene& os = out_scenes[s];
    os.scene_id = scenes[s].scene_id;
    os.dir = (staging / o.split / name6(os.scene_id)).string();
    for (const char* sub : {"depth", "mask", "mask_visib"})
      fs::create_directories(fs::path(os.dir) / sub);
  }

  // Render in parallel; frames are independent and seeded by (seed, scene, image).
  std::vector<bop::Frame> results(jobs.size());
  std::vector<int> distractor_counts(jobs.size(), 0);
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex mutex;
  int done = 0;
  auto worker = [&]() {
    for (;;) {
      const std::size_t k = next++;
      if (k >= jobs.size() || failed)
        return;
      try {
        const bop::Scene& src = scenes[jobs[k].scene];
        const bop::Scene& dst = out_scenes[jobs[k].scene];
        const bop::Frame& fr = src.frames.at(jobs[k].im_id);
        std::vector<bool> keep(fr.gt.size(), true);
        if (!o.objects.empty())
          for (std::size_t i = 0; i < fr.gt.size(); ++i)
            keep[i] = contains(o.objects, fr.gt[i].obj_id);
        const FrameResult r = renderBopFrame(fr, src.scene_id, meshes, o, keep);
        bop::Frame of;
        of.im_id = fr.im_id;
        of.K = fr.K;
        of.depth_scale = 1.0;
        bop::writeDepthPng(bop::depthPath(dst, fr.im_id), r.render.depth);
        for (std::size_t i = 0; i < r.instance_index.size(); ++i) {
          of.gt.push_back(fr.gt[std::size_t(r.instance_index[i])]);
          const InstanceStats& st = r.render.instances[i];
          of.info.push_back(toGtInfo(st));
          bop::writeMaskPng(bop::maskPath(dst, fr.im_id, int(i), false), st.mask);
          bop::writeMaskPng(bop::maskPath(dst, fr.im_id, int(i), true), st.mask_visib);
        }
        results[k] = std::move(of);
        distractor_counts[k] = int(r.scene.distractors.size());
        std::lock_guard<std::mutex> lock(mutex);
        ++done;
        if (progress)
          progress(done, int(jobs.size()), secondsSince(t0));
      }
      catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error)
          error = std::current_exception();
        failed = true;
        return;
      }
    }
  };
  const int nthreads = std::max(1, std::min<int>(o.threads, int(jobs.size())));
  std::vector<std::thread> pool;
  for (int t = 1; t < nthreads; ++t)
    pool.emplace_back(worker);
  worker();
  for (auto& t : pool)
    t.join();
  if (error)
    std::rethrow_exception(error);

  MakeDatasetSummary summary;
  for (std::size_t k = 0; k < jobs.size(); ++k) {
    summary.instances += int(results[k].gt.size());
    summary.distractors += distractor_counts[k];
    out_scenes[jobs[k].scene].frames[results[k].im_id] = std::move(results[k]);
  }
  summary.frames = int(jobs.size());
  for (const auto& s : out_scenes)
    bop::writeScene(s);
  // Every scene is complete: swap them in (an old scene is moved aside, then removed).
  for (const auto& s : out_scenes) {
    const fs::path final_dir = out / o.split / name6(s.scene_id);
    fs::create_directories(final_dir.parent_path());
    if (fs::exists(final_dir) || fs::is_symlink(final_dir))
      fs::rename(final_dir, staging / ("old_" + name6(s.scene_id)));
    fs::rename(s.dir, final_dir);
  }
  fs::remove_all(staging);
  cleanup.done = true;

  // A complete BOP dataset: models linked from the source.
  linkTo(out / "models", models_dir);
  if (fs::is_directory(fs::path(o.src) / "models_eval"))
    linkTo(out / "models_eval", fs::path(o.src) / "models_eval");
  if (fs::exists(fs::path(o.src) / "camera.json"))
    linkTo(out / "camera.json", fs::path(o.src) / "camera.json");
  writeStringAtomically((out / "dataset_config.json").string(), datasetConfigJson(o));
  summary.seconds = secondsSince(t0);
  return summary;
}

} // namespace hocp::dataset
