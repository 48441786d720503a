#include <hocp/eval/bop.h>
#include <hocp/core/atomic_file.h>
#include <hocp/core/json_range.h>

#include <Eigen/SVD>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <algorithm>
#include <limits>
#include <type_traits>

namespace fs = std::filesystem;
using nlohmann::json;

namespace hocp::bop {

namespace {

json readJson(const std::string& path)
{
  std::ifstream f(path);
  if (!f)
    throw Error("cannot open '" + path + "'");
  try {
    return json::parse(f);
  }
  catch (const json::exception& e) {
    throw Error("'" + path + "' is not valid JSON: " + e.what());
  }
}

template <typename T>
struct IsVector : std::false_type {
};
template <typename E>
struct IsVector<std::vector<E>> : std::true_type {
};

// json::get<int>() casts without a range check (found by fuzz/fuzz_bop_reader):
// integers are range-checked with jsonIntegerFits, lists element by element.
template <typename T>
T as(const json& v, const std::string& what)
{
  if constexpr (IsVector<T>::value) {
    if (!v.is_array())
      return v.get<T>(); // json's type error
    T out;
    out.reserve(v.size());
    for (const auto& e : v)
      out.push_back(as<typename T::value_type>(e, what));
    return out;
  }
  else if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    if (!jsonIntegerFits<T>(v))
      throw Error(what + " holds " + v.dump() + ", out of range for an integer");
    return v.get<T>();
  }
  else {
    return v.get<T>();
  }
}

// Typed access with an error that names the file and the key.
template <typename T>
T get(const json& j, const char* key, const std::string& where)
{
  if (!j.is_object() || !j.contains(key))
    throw Error(where + ": missing key '" + key + "'");
  try {
    return as<T>(j.at(key), where + ": key '" + key + "'");
  }
  catch (const json::exception& e) {
    throw Error(where + ": key '" + key + "' has the wrong type: " + e.what());
  }
}

int parseId(const std::string& s, const std::string& where)
{
  try {
    std::size_t pos = 0;
    const int v = std::stoi(s, &pos);
    if (pos != s.size() || v < 0)
      throw std::invalid_argument(s);
    return v;
  }
  catch (const std::exception&) {
    throw Error(where + ": '" + s + "' is not a non-negative integer id");
  }
}

Box boxFromJson(const json& j, const char* key, const std::string& where)
{
  const auto v = get<std::vector<int>>(j, key, where);
  if (v.size() != 4)
    throw Error(where + ": '" + key + "' must have 4 numbers");
  return Box{v[0], v[1], v[2], v[3]};
}

std::string imName(int im_id)
{
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06d", im_id);
  return buf;
}

void writeJson(const std::string& path, const json& j) { writeStringAtomically(path, j.dump(1) + "\n"); }

} // namespace

std::map<int, ObjectInfo> readModelsInfo(const std::string& path)
{
  const json j = readJson(path);
  if (!j.is_object())
    throw Error("'" + path + "': expected an object keyed by object id");
  std::map<int, ObjectInfo> out;
  for (const auto& [key, v] : j.items()) {
    const std::string where = path + " [" + key + "]";
    ObjectInfo o;
    o.id = parseId(key, where);
    o.diameter = get<double>(v, "diameter", where) * 1e-3;
    if (!(o.diameter > 0) || !std::isfinite(o.diameter))
      throw Error(where + ": diameter must be positive");
    o.min = Eigen::Vector3d(get<double>(v, "min_x", where), get<double>(v, "min_y", where),
                            get<double>(v, "min_z", where)) *
            1e-3;
    o.size = Eigen::Vector3d(get<double>(v, "size_x", where), get<double>(v, "size_y", where),
                             get<double>(v, "size_z", where)) *
             1e-3;
    o.symmetric = v.contains("symmetries_discrete") || v.contains("symmetries_continuous");
    out[o.id] = o;
  }
  return out;
}

Scene readScene(const std::string& scene_dir, int width, int height)
{
  Scene scene;
  scene.dir = scene_dir;
  scene.scene_id = parseId(fs::path(scene_dir).filename().string(), scene_dir);
  const std::string cam_path = scene_dir + "/scene_camera.json";
  const std::string gt_path = scene_dir + "/scene_gt.json";
  const std::string info_path = scene_dir + "/scene_gt_info.json";
  const json cam = readJson(cam_path);
  const json gt = readJson(gt_path);
  if (!cam.is_object() || !gt.is_object())
    throw Error(scene_dir + ": scene_camera.json and scene_gt.json must be objects keyed by image id");

  for (const auto& [key, v] : gt.items()) {
    const std::string where = gt_path + " [" + key + "]";
    Frame f;
    f.im_id = parseId(key, where);
    if (!cam.contains(key))
      throw Error(cam_path + ": no camera for image " + key + " listed in scene_gt.json");
    const json& c = cam.at(key);
    const std::string cwhere = cam_path + " [" + key + "]";
    const auto K = get<std::vector<double>>(c, "cam_K", cwhere);
    if (K.size() != 9)
      throw Error(cwhere + ": cam_K must have 9 numbers");
    f.K.fx = K[0];
    f.K.cx = K[2];
    f.K.fy = K[4];
    f.K.cy = K[5];
    f.K.width = width;
    f.K.height = height;
    f.K.pixel_center = 0.5;
    f.K.validate();
    f.depth_scale = c.contains("depth_scale") ? get<double>(c, "depth_scale", cwhere) : 1.0;
    if (!(f.depth_scale > 0))
      throw Error(cwhere + ": depth_scale must be positive");
    if (!v.is_array())
      throw Error(where + ": expected a list of instances");
    for (const auto& inst : v) {
      GtInstance g;
      g.obj_id = get<int>(inst, "obj_id", where);
      const auto R = get<std::vector<double>>(inst, "cam_R_m2c", where);
      const auto t = get<std::vector<double>>(inst, "cam_t_m2c", where);
      if (R.size() != 9 || t.size() != 3)
        throw Error(where + ": cam_R_m2c needs 9 and cam_t_m2c 3 numbers");
      Eigen::Matrix3d Rm;
      Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
      // Annotations are stored with a few digits: re-orthonormalise what is nearly a
      // rotation, refuse what is not one at all.
      if (!Rm.allFinite() || std::abs(Rm.determinant() - 1.0) > 0.05 ||
          (Rm * Rm.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 0.05)
        throw Error(where + ": cam_R_m2c is not a rotation matrix (det " + std::to_string(Rm.determinant()) + ")");
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(Rm, Eigen::ComputeFullU | Eigen::ComputeFullV);
      g.pose.linear() = svd.matrixU() * svd.matrixV().transpose();
      g.pose.translation() = Eigen::Vector3d(t[0], t[1], t[2]) * 1e-3;
      f.gt.push_back(g);
    }
    scene.frames[f.im_id] = f;
  }

  if (fs::exists(info_path)) {
    const json info = readJson(info_path);
    for (auto& [im_id, f] : scene.frames) {
      const std::string key = std::to_string(im_id);
      const std::string where = info_path + " [" + key + "]";
      if (!info.contains(key))
        throw Error(where + ": missing (image listed in scene_gt.json)");
      const json& list = info.at(key);
      if (!list.is_array() || list.size() != f.gt.size())
        throw Error(where + ": expected " + std::to_string(f.gt.size()) + " entries");
      for (const auto& e : list) {
        GtInfo gi;
        gi.bbox_obj = boxFromJson(e, "bbox_obj", where);
        gi.bbox_visib = boxFromJson(e, "bbox_visib", where);
        gi.px_count_all = get<int>(e, "px_count_all", where);
        gi.px_count_valid = e.contains("px_count_valid") ? get<int>(e, "px_count_valid", where) : 0;
        gi.px_count_visib = get<int>(e, "px_count_visib", where);
        gi.visib_fract = get<double>(e, "visib_fract", where);
        f.info.push_back(gi);
      }
    }
  }
  return scene;
}

std::vector<Scene> readSplit(const std::string& root, const std::string& split)
{
  const fs::path dir = fs::path(root) / split;
  if (!fs::is_directory(dir))
    throw Error("'" + dir.string() + "' is not a folder (expected a BOP dataset root)");
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (e.is_directory() && n.size() == 6 && n.find_first_not_of("0123456789") == std::string::npos)
      names.push_back(e.path().string());
  }
  std::sort(names.begin(), names.end());
  if (names.empty())
    throw Error("'" + dir.string() + "' holds no scene folders (six-digit names)");
  std::vector<Scene> scenes;
  for (const auto& n : names)
    scenes.push_back(readScene(n));
  return scenes;
}

std::string depthPath(const Scene& scene, int im_id) { return scene.dir + "/depth/" + imName(im_id) + ".png"; }

std::string rgbPath(const Scene& scene, int im_id) { return scene.dir + "/rgb/" + imName(im_id) + ".png"; }

std::string maskPath(const Scene& scene, int im_id, int instance, bool visible_only)
{
  return scene.dir + (visible_only ? "/mask_visib/" : "/mask/") + imName(im_id) + "_" + imName(instance) + ".png";
}

std::string modelPath(const std::string& models_dir, int obj_id)
{
  return models_dir + "/obj_" + imName(obj_id) + ".ply";
}

void writeScene(const Scene& scene)
{
  json cam = json::object(), gt = json::object(), info = json::object();
  bool has_info = false;
  for (const auto& [im_id, f] : scene.frames) {
    const std::string key = std::to_string(im_id);
    cam[key] = {{"cam_K", {f.K.fx, 0.0, f.K.cx, 0.0, f.K.fy, f.K.cy, 0.0, 0.0, 1.0}}, {"depth_scale", f.depth_scale}};
    json list = json::array();
    for (const auto& g : f.gt) {
      std::vector<double> R(9), t(3);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          R[r * 3 + c] = g.pose.linear()(r, c);
      for (int k = 0; k < 3; ++k)
        t[k] = g.pose.translation()[k] * 1e3;
      list.push_back({{"cam_R_m2c", R}, {"cam_t_m2c", t}, {"obj_id", g.obj_id}});
    }
    gt[key] = list;
    // Every frame whose instances all have their info, a frame without instances too (an
    // empty list: a dataset rendered with some of the objects leaves frames empty, and a
    // reader wants an entry for each frame of scene_gt.json).
    if (f.info.size() == f.gt.size()) {
      has_info = has_info || !f.info.empty();
      json il = json::array();
      for (const auto& i : f.info)
        il.push_back({{"bbox_obj", {i.bbox_obj.x, i.bbox_obj.y, i.bbox_obj.width, i.bbox_obj.height}},
                      {"bbox_visib", {i.bbox_visib.x, i.bbox_visib.y, i.bbox_visib.width, i.bbox_visib.height}},
                      {"px_count_all", i.px_count_all},
                      {"px_count_valid", i.px_count_valid},
                      {"px_count_visib", i.px_count_visib},
                      {"visib_fract", i.visib_fract}});
      info[key] = il;
    }
  }
  fs::create_directories(scene.dir);
  writeJson(scene.dir + "/scene_camera.json", cam);
  writeJson(scene.dir + "/scene_gt.json", gt);
  if (has_info)
    writeJson(scene.dir + "/scene_gt_info.json", info);
}

DepthImage readDepthPng(const std::string& path, double depth_scale, int expected_width, int expected_height)
{
  if (!fs::exists(path))
    throw Error("depth image '" + path + "' does not exist");
  const cv::Mat m = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (m.empty())
    throw Error("depth image '" + path + "' could not be decoded");
  if (m.type() != CV_16UC1)
    throw Error("depth image '" + path + "' must be 16-bit single-channel (BOP depth), got " +
                std::to_string(m.channels()) + " channel(s) of " + (m.depth() == CV_8U ? "8-bit" : "other") + " data");
  if ((expected_width > 0 && m.cols != expected_width) || (expected_height > 0 && m.rows != expected_height))
    throw Error("depth image '" + path + "' is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                ", the camera says " + std::to_string(expected_width) + "x" + std::to_string(expected_height));
  DepthImage d(m.cols, m.rows, 0.f);
  const double to_m = depth_scale * 1e-3;
  for (int y = 0; y < m.rows; ++y) {
    const auto* row = m.ptr<std::uint16_t>(y);
    for (int x = 0; x < m.cols; ++x)
      d(x, y) = float(row[x] * to_m);
  }
  return d;
}

namespace {

struct PngHeader {
  int width = 0, height = 0, bit_depth = 0, colour_type = -1;
};

// The IHDR chunk, which the PNG format puts first: size and pixel type without decoding.
PngHeader readPngHeader(const std::string& path, const std::string& what)
{
  std::ifstream f(path, std::ios::binary);
  if (!f)
    throw Error(what + " '" + path + "' cannot be opened");
  unsigned char b[26] = {};
  f.read(reinterpret_cast<char*>(b), sizeof b);
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (f.gcount() != std::streamsize(sizeof b) || !std::equal(sig, sig + 8, b) ||
      std::string(reinterpret_cast<char*>(b + 12), 4) != "IHDR")
    throw Error(what + " '" + path + "' is not a PNG file");
  auto be32 = [&](int o) {
    return (std::uint32_t(b[o]) << 24) | (std::uint32_t(b[o + 1]) << 16) | (std::uint32_t(b[o + 2]) << 8) |
           std::uint32_t(b[o + 3]);
  };
  PngHeader h;
  const std::uint32_t w = be32(16), hh = be32(20);
  if (w == 0 || hh == 0 || w > 1u << 16 || hh > 1u << 16)
    throw Error(what + " '" + path + "' claims a size of " + std::to_string(w) + "x" + std::to_string(hh));
  h.width = int(w);
  h.height = int(hh);
  h.bit_depth = b[24];
  h.colour_type = b[25];
  return h;
}

std::string listedBy(const Scene& scene, int im_id)
{
  return scene.dir + "/scene_gt.json [" + std::to_string(im_id) + "]";
}

} // namespace

void checkDepthFiles(const Scene& scene, const std::vector<int>& im_ids)
{
  std::vector<int> ids = im_ids;
  if (ids.empty())
    for (const auto& [id, f] : scene.frames)
      ids.push_back(id);
  for (int id : ids) {
    const auto it = scene.frames.find(id);
    if (it == scene.frames.end())
      throw Error(scene.dir + "/scene_gt.json: no image " + std::to_string(id));
    const Frame& f = it->second;
    const std::string path = depthPath(scene, id);
    const std::string what = listedBy(scene, id) + ": depth image";
    if (!fs::exists(path))
      throw Error(what + " '" + path + "' does not exist");
    const PngHeader h = readPngHeader(path, what);
    if (h.bit_depth != 16 || h.colour_type != 0) {
      const char* kind = h.colour_type == 0   ? "grey"
                         : h.colour_type == 2 ? "RGB"
                         : h.colour_type == 3 ? "palette"
                         : h.colour_type == 4 ? "grey+alpha"
                         : h.colour_type == 6 ? "RGBA"
                                              : "unknown";
      throw Error(what + " '" + path + "' must be 16-bit single-channel (BOP depth), got " +
                  std::to_string(h.bit_depth) + "-bit " + kind);
    }
    if (h.width != f.K.width || h.height != f.K.height)
      throw Error(what + " '" + path + "' is " + std::to_string(h.width) + "x" + std::to_string(h.height) +
                  ", the camera says " + std::to_string(f.K.width) + "x" + std::to_string(f.K.height));
  }
}

DepthImage readFrameDepth(const Scene& scene, int im_id)
{
  const auto it = scene.frames.find(im_id);
  if (it == scene.frames.end())
    throw Error(scene.dir + "/scene_gt.json: no image " + std::to_string(im_id));
  checkDepthFiles(scene, {im_id});
  const Frame& f = it->second;
  try {
    return readDepthPng(depthPath(scene, im_id), f.depth_scale, f.K.width, f.K.height);
  }
  catch (const Error& e) {
    throw Error(listedBy(scene, im_id) + ": " + e.what());
  }
}

void checkModelDiameter(const std::string& model_path, double mesh_diameter, const std::string& info_path,
                        double info_diameter)
{
  if (!(info_diameter > 0) || !std::isfinite(mesh_diameter))
    throw Error("'" + model_path + "': cannot compare its diameter with " + info_path);
  const double ratio = mesh_diameter / info_diameter;
  if (ratio >= 0.5 && ratio <= 2.0)
    return;
  // The unit the file would be in if models_info.json is right (files are read as mm).
  std::string unit;
  const double l = std::log10(ratio);
  if (std::abs(l + 3) < 0.5)
    unit = "it looks like it is in metres";
  else if (std::abs(l + 2) < 0.5)
    unit = "it looks like it is in decimetres";
  else if (std::abs(l + 1) < 0.5)
    unit = "it looks like it is in centimetres";
  else if (std::abs(l - 3) < 0.5)
    unit = "it looks like it is in micrometres (or models_info.json gives metres)";
  else
    unit = "it does not look like the same object in another unit";
  char buf[256];
  std::snprintf(buf, sizeof buf, "read as millimetres its diameter is %.4g mm, %s says %.4g mm (ratio %.3g)",
                mesh_diameter * 1e3, info_path.c_str(), info_diameter * 1e3, ratio);
  throw Error("model '" + model_path + "': " + buf + "; " + unit + ", but BOP models are in millimetres");
}

void writeDepthPng(const std::string& path, const DepthImage& depth)
{
  cv::Mat m(depth.height, depth.width, CV_16UC1);
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x) {
      const double mm = std::round(double(depth(x, y)) * 1e3);
      m.at<std::uint16_t>(y, x) = (std::isfinite(mm) && mm > 0) ? std::uint16_t(std::min(mm, 65535.0)) : 0;
    }
  writeFileAtomically(path, [&](const std::string& tmp) {
    if (!cv::imwrite(tmp + ".png", m))
      throw Error("cannot write '" + path + "'");
    fs::rename(tmp + ".png", tmp); // imwrite picks the codec from the extension
  });
}

void writeMaskPng(const std::string& path, const Image<std::uint8_t>& mask)
{
  cv::Mat m(mask.height, mask.width, CV_8UC1);
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x)
      m.at<std::uint8_t>(y, x) = mask(x, y) ? 255 : 0;
  writeFileAtomically(path, [&](const std::string& tmp) {
    if (!cv::imwrite(tmp + ".png", m))
      throw Error("cannot write '" + path + "'");
    fs::rename(tmp + ".png", tmp);
  });
}

void writeResultsCsv(const std::string& path, const std::vector<Estimate>& estimates)
{
  std::ostringstream os;
  os << "scene_id,im_id,obj_id,score,R,t,time\n";
  os << std::setprecision(9);
  for (const auto& e : estimates) {
    const Eigen::Matrix3d R = e.pose.rotation();
    const Eigen::Vector3d t = e.pose.translation() * 1000.0;
    os << e.scene_id << ',' << e.im_id << ',' << e.obj_id << ',' << e.score << ',';
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        os << R(i, j) << ((i == 2 && j == 2) ? ',' : ' ');
    os << t.x() << ' ' << t.y() << ' ' << t.z() << ',' << e.seconds << '\n';
  }
  writeStringAtomically(path, os.str());
}

} // namespace hocp::bop
