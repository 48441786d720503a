#pragma once
// The benchmark dataset generator (doc/benchmark.md "Scenes", doc/dataset.md): renders the
// frames of a BOP source (real poses and intrinsics) with the table, distractors and the
// Kinect v1 sensor model, and writes a complete BOP dataset. Shared by hocp_make_dataset,
// hocp_check_dataset and the tests.
#include <hocp/eval/bop.h>
#include <hocp/render/scene.h>
#include <hocp/render/sensor_model.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

/** \brief The benchmark dataset generator (hocp_make_dataset). */
namespace hocp::dataset {

/** \brief What makeDataset() renders and where it writes. */
struct MakeDatasetOptions {
  std::string src;            ///< BOP dataset root (`models/`, `split/scene/...`)
  std::string out;            ///< output dataset root
  std::string split = "test"; ///< the BOP split read and written
  std::vector<int> scenes;    ///< scene ids; empty = every scene of the split
  std::vector<int> frames;    ///< image ids; empty = every frame
  /// Object ids rendered and annotated; empty = all. The table is always fitted from all
  /// annotated instances of the frame, so it does not move with this choice.
  std::vector<int> objects;
  bool sensor = true;         ///< apply the Kinect v1 model (false: clean depth)
  KinectV1Options kinect;     ///< seed is replaced per frame (see frameSeed)
  SceneOptions scene;         ///< table and distractors; distractor seed per frame
  std::uint64_t seed = 1;     ///< dataset seed (frameSeed() derives the frames' seeds)
  double visib_delta = 0.015; ///< BOP calc_gt_info delta (metres)
  bool overwrite = false;     ///< allow a non-empty output folder (see makeDataset())
  int threads = 2;            ///< frames rendered in parallel
  ///@{
  int width = 640, height = 480; ///< image size
  ///@}
};

/** \brief Seed of one frame's randomness (distractors: stream 0, sensor: stream 1). */
std::uint64_t frameSeed(std::uint64_t seed, int scene_id, int im_id, int stream);

/** \brief Loaded object meshes (metres) by object id. */
using MeshMap = std::map<int, std::shared_ptr<const Mesh>>;
/** \brief Loads `models_dir/obj_OOOOOO.ply` (millimetres) of each id; if
 *  `models_dir/models_info.json` exists, each id must be in it and each diameter within
 *  0.5..2 times its diameter (bop::checkModelDiameter).
 *  \throws hocp::Error naming a missing or unreadable model. */
MeshMap loadModels(const std::string& models_dir, const std::vector<int>& obj_ids);

/** \brief One frame composed and rendered as the generator does it. keep[i] says whether
 *  instance i of frame.gt is rendered (empty: all). The result's objects / instances are
 *  the kept ones, in order. */
struct FrameResult {
  ComposedScene scene;             ///< what was rendered
  RenderedFrame render;            ///< depth, labels and per-instance statistics
  std::vector<int> instance_index; ///< index in frame.gt of each kept instance
};
/** \brief Composes and renders one BOP frame as makeDataset() does (see FrameResult). */
FrameResult renderBopFrame(const bop::Frame& frame, int scene_id, const MeshMap& meshes,
                           const MakeDatasetOptions& options, const std::vector<bool>& keep = {});

/** \brief GtInfo from the renderer's statistics. */
bop::GtInfo toGtInfo(const InstanceStats& s);

/** \brief What makeDataset() wrote. */
struct MakeDatasetSummary {
  ///@{
  int frames = 0, instances = 0, distractors = 0; ///< totals over the dataset
  ///@}
  double seconds = 0; ///< wall clock
};

/** \brief Progress callback: frames done, total, seconds since start. */
using Progress = std::function<void(int done, int total, double seconds)>;

/** \brief Generates the dataset. Refuses a non-empty output folder unless
 *  options.overwrite (then only the scene folders it writes, the model links and
 *  dataset_config.json are replaced). Writes `out/split/scene/{depth,mask,mask_visib}/`
 *  PNGs, scene_gt.json, scene_camera.json, scene_gt_info.json, links `out/models` and
 *  `out/models_eval` (and camera.json) to the source, and `out/dataset_config.json`
 *  with every option. Scenes are rendered into `out/.hocp_make_dataset.partial/` and
 *  moved to their real names only when every frame is written, so a run that fails (or
 *  whose progress callback throws) leaves no partial scene and the old dataset intact.
 *  \throws hocp::Error */
MakeDatasetSummary makeDataset(const MakeDatasetOptions& options, const Progress& progress = {});

/** \brief dataset_config.json as written by makeDataset(). */
std::string datasetConfigJson(const MakeDatasetOptions& options);
/** \brief Reads a dataset_config.json back into options. \throws hocp::Error */
MakeDatasetOptions readDatasetConfig(const std::string& path);

} // namespace hocp::dataset
