#pragma once
// BOP dataset I/O (https://github.com/thodan/bop_toolkit docs/bop_datasets_format.md).
// Files store millimetres; everything returned here is in metres (see camera.h).
#include <hocp/core/camera.h>

#include <map>
#include <string>
#include <vector>

/** \brief BOP dataset files: models_info, scene_gt, scene_camera, scene_gt_info and the
 *  depth and mask PNGs. Metres in memory, millimetres in the files. */
namespace hocp::bop {

/** \brief One entry of models_info.json. */
struct ObjectInfo {
  int id = 0;                    ///< BOP object id
  double diameter = 0;           ///< metres
  Eigen::Vector3d min{0, 0, 0};  ///< bounding-box corner, metres
  Eigen::Vector3d size{0, 0, 0}; ///< bounding-box size, metres
  bool symmetric = false;        ///< has symmetries_discrete or symmetries_continuous
};

/** \brief One annotated instance (scene_gt.json entry). */
struct GtInstance {
  int obj_id = 0;               ///< BOP object id
  Pose pose = Pose::Identity(); ///< model to camera, metres
};

/** \brief scene_gt_info.json entry of an instance. */
struct GtInfo {
  ///@{
  Box bbox_obj, bbox_visib; ///< whole and visible silhouette (see hocp::InstanceStats)
  ///@}
  ///@{
  int px_count_all = 0, px_count_valid = 0, px_count_visib = 0; ///< BOP's pixel counts
  ///@}
  double visib_fract = 0; ///< visible fraction of the silhouette
};

/** \brief One image of a scene: camera and annotations. */
struct Frame {
  int im_id = 0;              ///< BOP image id
  Intrinsics K;               ///< from scene_camera.json
  double depth_scale = 1.0;   ///< depth PNG value * depth_scale = millimetres
  std::vector<GtInstance> gt; ///< scene_gt.json entries, in file order
  std::vector<GtInfo> info;   ///< same order as gt; empty if scene_gt_info.json is absent
};

/** \brief One scene folder and its frames. */
struct Scene {
  int scene_id = 0;            ///< BOP scene id (the folder name)
  std::string dir;             ///< e.g. `root/test/000002`
  std::map<int, Frame> frames; ///< by im_id
};

/** \brief Reads models_info.json. \throws hocp::Error naming the file and key on bad input. */
std::map<int, ObjectInfo> readModelsInfo(const std::string& path);

/** \brief Reads scene_camera.json, scene_gt.json and (if present) scene_gt_info.json of a
 *  scene folder. Frames listed in scene_gt.json without a camera entry are an error. */
Scene readScene(const std::string& scene_dir, int width = 640, int height = 480);

/** \brief Every scene folder (6-digit name) under `root/split`, read with readScene(). */
std::vector<Scene> readSplit(const std::string& root, const std::string& split = "test");

/** \brief `dir/depth/IIIIII.png`: the paths inside a scene folder follow BOP's naming. */
std::string depthPath(const Scene& scene, int im_id);
/** \brief `dir/rgb/IIIIII.png`. */
std::string rgbPath(const Scene& scene, int im_id);
/** \brief `dir/mask/IIIIII_NNNNNN.png`, or under mask_visib/ if visible_only. */
std::string maskPath(const Scene& scene, int im_id, int instance, bool visible_only);
/** \brief `models_dir/obj_OOOOOO.ply`. */
std::string modelPath(const std::string& models_dir, int obj_id);

/** \brief Writes scene_gt.json, scene_camera.json and scene_gt_info.json (the last only if
 *  frames carry info), each atomically. */
void writeScene(const Scene& scene);

/** \brief 16-bit PNG depth: value * depth_scale millimetres; 0 = no depth.
 *  \throws hocp::Error if the file is missing, not 16-bit single channel, or of
 *  another size than expected (when expected_width/height > 0). */
DepthImage readDepthPng(const std::string& path, double depth_scale = 1.0, int expected_width = 0,
                        int expected_height = 0);
/** \brief Checks, from the PNG headers only, that every frame of the scene has its depth
 *  PNG and that it is 16-bit single-channel of the camera's width x height (frame.K).
 *  im_ids: the frames to check (empty: all).
 *  \throws hocp::Error naming the scene_gt.json entry, the file and what is wrong. */
void checkDepthFiles(const Scene& scene, const std::vector<int>& im_ids = {});

/** \brief The depth of one frame (readDepthPng with the frame's depth_scale and camera
 *  size); the error names the scene_gt.json entry that lists the image. */
DepthImage readFrameDepth(const Scene& scene, int im_id);

/** \brief Refuses a model whose loaded diameter (metres, read as millimetres) is not within
 *  0.5..2 times models_info.json's, naming the model file and the unit it looks like
 *  (metres, centimetres, ...). \throws hocp::Error */
void checkModelDiameter(const std::string& model_path, double mesh_diameter, const std::string& info_path,
                        double info_diameter);

/** \brief Writes depth (metres) as uint16 millimetres (depth_scale 1), atomically. */
void writeDepthPng(const std::string& path, const DepthImage& depth);
/** \brief Writes an 8-bit mask (255 where mask(x, y)), atomically. */
void writeMaskPng(const std::string& path, const Image<std::uint8_t>& mask);

/** \brief One line of a BOP results file: an estimated pose of an object in an image. */
struct Estimate {
  ///@{
  int scene_id = 0, im_id = 0, obj_id = 0; ///< which image and object
  ///@}
  double score = 0;             ///< the method's confidence
  Pose pose = Pose::Identity(); ///< model to camera (metres; written in millimetres)
  double seconds = 0;           ///< time of the image (BOP: the same for all its estimates)
};

/** \brief Writes a BOP results CSV (scene_id,im_id,obj_id,score,R,t,time: R row-major, t in
 *  mm, time in s), atomically. \throws hocp::Error naming the path when it cannot be written. */
void writeResultsCsv(const std::string& path, const std::vector<Estimate>& estimates);

} // namespace hocp::bop
