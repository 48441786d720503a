// The fuzz targets' logic (see fuzz_entries.h and fuzz/README.md for the input layouts).
#include "fuzz_entries.h"

#include <hocp/eval/bop.h>
#include <hocp/features/ibs.h>
#include <hocp/ml/forest_io.h>
#include <hocp/registration/ihf.h>
#include <hocp/core/camera.h>
#include <hocp/render/synthetic.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <vector>

namespace fs = std::filesystem;

namespace hocp::fuzz {

namespace {

/** A broken promise of the code under test: print it and abort (libFuzzer saves the input). */
[[noreturn]] void finding(const std::string& what)
{
  std::fprintf(stderr, "FUZZ FINDING: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

void writeFile(const std::string& path, const std::string& bytes)
{
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), std::streamsize(bytes.size()));
  if (!f)
    finding("cannot write the scratch file " + path);
}

std::string readFile(const std::string& path)
{
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

constexpr std::size_t kForestHeaderBytes = 8 + 4 + 8; // magic, version, payload size

/** Walks every tree with two query patches (one with members, one empty). */
void exerciseForest(const ml::HoughForest& forest)
{
  const ml::PatchStore& t = forest.templates();
  if (forest.empty())
    return;
  ml::PatchStore query(t.dims(), t.grid());
  std::vector<ml::MemberRef> members;
  for (int k = 0; k < 64; ++k) {
    ml::MemberRef m;
    m.a = std::int16_t(k % 9 - 4);
    m.b = std::int16_t((k / 9) % 9 - 4);
    m.z = std::int16_t((k * 7) % 11 - 5);
    m.bin = std::uint16_t((k * 37) % t.dims());
    members.push_back(m);
  }
  const int a = query.add(members.data(), members.size(), 8);
  const int b = query.add(nullptr, 0, 1);
  std::vector<const ml::Leaf*> leaves;
  for (int id : {a, b}) {
    forest.leaves(query, id, leaves);
    if (leaves.size() != forest.trees().size())
      finding("HoughForest::leaves returned " + std::to_string(leaves.size()) + " leaves for " +
              std::to_string(forest.trees().size()) + " trees");
    double sum = 0;
    for (const ml::Leaf* l : leaves) {
      sum += l->weight;
      for (const ml::Vote& v : l->votes)
        sum += v.offset.x() + v.rotation.w();
    }
    volatile double sink = sum;
    (void)sink;
  }
}

// ---- depth input --------------------------------------------------------------------------

/** Reads the fuzz input front to back; past the end every read gives zeros. */
class ByteReader {
public:
  ByteReader(const std::uint8_t* data, std::size_t size) : p_(data), n_(size) {}
  std::uint8_t u8() { return pos_ < n_ ? p_[pos_++] : 0; }
  template <typename T>
  T raw()
  {
    unsigned char buf[sizeof(T)] = {};
    for (std::size_t k = 0; k < sizeof(T); ++k)
      buf[k] = u8();
    T v;
    std::memcpy(&v, buf, sizeof(T));
    return v;
  }
  const std::uint8_t* rest() const { return p_ + pos_; }
  std::size_t remaining() const { return n_ - pos_; }

private:
  const std::uint8_t* p_;
  std::size_t n_, pos_ = 0;
};

constexpr int kMaxSide = 64; // the raw image is at most 64 x 64, a decoded PNG too

struct DepthTarget {
  std::shared_ptr<const IhfModel> model;
  std::unique_ptr<IhfEstimator> estimator;
};

DepthTarget& depthTarget()
{
  static DepthTarget target = [] {
    // OpenCV reads this once, at its first decode: a PNG header that claims a huge image is
    // refused instead of allocated (the depth target only runs images up to 64 x 64).
    setenv("OPENCV_IO_MAX_IMAGE_PIXELS", "1048576", 0);
    const auto t0 = std::chrono::steady_clock::now();
    IhfTrainingOptions o = IhfTrainingOptions::quick(0.8);
    o.views.level = 0;
    o.views.rolls_deg = {0};
    o.scales = {1.0};
    o.patches_per_view = 30;
    o.N = 24;
    o.hocp.d = 128;
    o.grid = 4;
    o.forest.trees = 1;
    o.forest.max_depth = 8;
    o.forest.min_leaf = 4;
    o.forest.templates = 4;
    o.forest.thresholds = 4;
    o.forest.threads = 1;
    DepthTarget t;
    t.model = trainIhf(makeDemoObject(), o);
    t.estimator = std::make_unique<IhfEstimator>(t.model);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "fuzz_depth_input: tiny forest trained in %.2f s (%zu tree nodes)\n", s,
                 t.model->forest.trees().at(0).nodes.size());
    return t;
  }();
  return target;
}

} // namespace

const std::string& scratchDir()
{
  static const std::string dir = [] {
    std::string tmpl = (fs::temp_directory_path() / "hocp_fuzz_XXXXXX").string();
    if (!mkdtemp(tmpl.data()))
      finding("cannot create a scratch folder under " + fs::temp_directory_path().string());
    static std::string to_remove;
    to_remove = tmpl;
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(to_remove, ec);
    });
    return tmpl;
  }();
  return dir;
}

std::string forestPayload(const std::string& file)
{
  if (file.size() < kForestHeaderBytes + 8)
    return {};
  return file.substr(kForestHeaderBytes, file.size() - kForestHeaderBytes - 8);
}

std::string makeSeedForestFile(bool with_background)
{
  IhfModel m;
  m.options = IhfTrainingOptions::quick(0.8);
  m.options.grid = 2;
  m.info.name = "seed";
  m.info.diameter = 0.1;
  m.mesh.name = "seed";
  m.mesh.vertices = {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.1f, 0}, {0, 0, 0.1f}};
  m.mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  const int d = m.options.hocp.d, G = m.options.grid;
  ml::PatchStore& t = m.forest.mutableTemplates();
  t = ml::PatchStore(d, G);
  std::vector<std::uint16_t> hist(static_cast<std::size_t>(d));
  std::vector<std::uint32_t> slabs(std::size_t(G) * G);
  for (int k = 0; k < 2; ++k) {
    for (int i = 0; i < d; ++i)
      hist[std::size_t(i)] = std::uint16_t((i * (k + 3)) % 5);
    for (std::size_t c = 0; c < slabs.size(); ++c)
      slabs[c] = 0xFu << (4 * ((c + std::size_t(k)) % 8));
    t.addTemplate(8 + 4 * k, hist.data(), slabs.data());
  }
  ml::Tree tree;
  tree.depth = 2;
  auto split = [](int left, int right, int tmpl, float thr) {
    ml::TreeNode n;
    n.left = left;
    n.right = right;
    n.template_id = tmpl;
    n.threshold = thr;
    return n;
  };
  auto leaf = [](int id) {
    ml::TreeNode n;
    n.leaf = id;
    return n;
  };
  tree.nodes = {split(1, 2, 0, 5.f), split(3, 4, 1, 3.f), leaf(0), leaf(1), leaf(2)};
  for (int l = 0; l < 3; ++l) {
    ml::Leaf lf;
    for (int v = 0; v <= l % 2; ++v) {
      ml::Vote vote;
      vote.offset = Eigen::Vector3f(0.01f * l, -0.02f * v, 0.03f);
      vote.rotation = Eigen::Quaternionf(Eigen::AngleAxisf(0.3f * (l + v), Eigen::Vector3f::UnitZ()));
      lf.votes.push_back(vote);
    }
    lf.weight = 1.f / float(lf.votes.size());
    if (with_background) // a forest that knows background: written as format version 2
      lf.foreground = 0.25f + 0.25f * float(l);
    tree.leaves.push_back(lf);
  }
  m.forest.mutableTrees() = {tree};
  m.forest.setDepthEps(2.f);
  const std::string path = scratchDir() + "/seed.ihf";
  m.save(path);
  return readFile(path);
}

std::string forestFileFromInput(const std::uint8_t* data, std::size_t size)
{
  const std::string rest = size > 0 ? std::string(reinterpret_cast<const char*>(data) + 1, size - 1) : std::string();
  // First byte: R = the bytes as they are, 2 = a version-2 payload, else a version-1 one.
  if (size > 0 && data[0] == 'R')
    return rest;
  return ml::frameForestPayload(rest, size > 0 && data[0] == '2' ? 2 : 1);
}

int fuzzForestLoad(const std::uint8_t* data, std::size_t size)
{
  const std::string bytes = forestFileFromInput(data, size);
  ml::HoughForest forest;
  std::string blob;
  try {
    ml::loadForestFromBytes(bytes, "fuzz", forest, &blob);
  }
  catch (const Error&) {
    return 0; // the promised failure
  }
  exerciseForest(forest);
  // The same bytes as an .ihf model: JSON header, mesh blob, consistency checks.
  const std::string path = scratchDir() + "/forest.ihf";
  writeFile(path, bytes);
  try {
    const auto m = IhfModel::load(path);
    for (const auto& tri : m->mesh.triangles)
      if (tri.minCoeff() < 0 || std::size_t(tri.maxCoeff()) >= m->mesh.vertices.size())
        finding("IhfModel::load accepted a face with a bad vertex index");
    exerciseForest(m->forest);
  }
  catch (const Error&) {
  }
  return 0;
}

int fuzzBopReader(const std::uint8_t* data, std::size_t size)
{
  if (size == 0)
    return 0;
  const char selector = char(data[0]);
  const std::string rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::string& dir = scratchDir();
  if (selector == 'm') {
    const std::string path = dir + "/models_info.json";
    writeFile(path, rest);
    try {
      for (const auto& [id, o] : bop::readModelsInfo(path)) {
        if (id != o.id || id < 0)
          finding("readModelsInfo: entry " + std::to_string(id) + " has id " + std::to_string(o.id));
        if (!(o.diameter > 0) || !std::isfinite(o.diameter))
          finding("readModelsInfo returned a diameter that is not positive and finite");
      }
    }
    catch (const Error&) {
    }
    return 0;
  }
  // scene_gt.json # scene_camera.json [# scene_gt_info.json]
  std::vector<std::string> parts(1);
  for (char c : rest) {
    if (c == '#' && parts.size() < 3)
      parts.emplace_back();
    else
      parts.back() += c;
  }
  const std::string scene = dir + "/000001";
  fs::create_directories(scene);
  const char* names[3] = {"/scene_gt.json", "/scene_camera.json", "/scene_gt_info.json"};
  for (std::size_t k = 0; k < 3; ++k) {
    if (k < parts.size())
      writeFile(scene + names[k], parts[k]);
    else
      fs::remove(scene + names[k]);
  }
  int width = 640, height = 480;
  if (selector != 's') {
    const auto b = std::uint8_t(selector);
    width = int(b % 16) * 40 - 40;  // -40 .. 560
    height = int(b / 16) * 30 - 30; // -30 .. 420
  }
  try {
    const bop::Scene s = bop::readScene(scene, width, height);
    for (const auto& [im_id, f] : s.frames) {
      if (im_id != f.im_id)
        finding("readScene: frame key and im_id differ");
      try {
        f.K.validate();
      }
      catch (const Error& e) {
        finding(std::string("readScene returned intrinsics that do not validate: ") + e.what());
      }
      if (!(f.depth_scale > 0) || !std::isfinite(f.depth_scale))
        finding("readScene returned a depth_scale that is not positive and finite");
      if (!f.info.empty() && f.info.size() != f.gt.size())
        finding("readScene: info and gt sizes differ");
      for (const auto& g : f.gt) {
        const Eigen::Matrix3d R = g.pose.linear();
        if (!R.allFinite() || (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6)
          finding("readScene returned a rotation that is not orthonormal");
        if (!g.pose.translation().allFinite())
          finding("readScene returned a translation that is not finite");
      }
    }
  }
  catch (const Error&) {
  }
  return 0;
}

void fuzzDepthInputInit() { depthTarget(); }

int fuzzDepthInput(const std::uint8_t* data, std::size_t size)
{
  DepthTarget& target = depthTarget();
  ByteReader in(data, size);
  const std::uint8_t flags = in.u8();
  const bool png = flags & 0x80, float_depth = flags & 0x01, organized = flags & 0x02;
  int w = 1 + in.u8() % kMaxSide, h = 1 + in.u8() % kMaxSide;

  const std::uint8_t kmode = in.u8();
  double fx, fy, cx, cy, pc;
  if (kmode & 1) { // raw floats: NaN, inf, negative, zero, ...
    fx = in.raw<float>();
    fy = in.raw<float>();
    cx = in.raw<float>();
    cy = in.raw<float>();
    pc = in.raw<float>();
  }
  else { // plausible values derived from bytes (fx in 0.25 .. 16.2 times the width)
    fx = 0.25 + in.u8() / 16.0;
    fy = 0.25 + in.u8() / 16.0;
    cx = in.u8() / 255.0;
    cy = in.u8() / 255.0;
    pc = (kmode & 2) ? 0.0 : 0.5;
  }
  int kw = 0, kh = 0;
  if (kmode & 4) { // a size that need not match the image
    kw = in.raw<std::int16_t>();
    kh = in.raw<std::int16_t>();
  }
  const std::uint8_t bmode = in.u8();
  Box box;
  if (bmode & 1)
    box = Box{in.raw<std::int32_t>(), in.raw<std::int32_t>(), in.raw<std::int32_t>(), in.raw<std::int32_t>()};
  else if (!(bmode & 2))
    box = Box{std::int8_t(in.u8()), std::int8_t(in.u8()), in.u8() % 80, in.u8() % 80};
  // else: the empty box (the whole image for depthToPoints, an error for estimate)
  const std::uint8_t o1 = in.u8(), o2 = in.u8();
  IhfOptions opt;
  opt.iterations = o1 % 3;
  opt.stride = 2 + (o1 >> 2) % 7; // 2..8: stride 1 (4x the patches) would dominate the time
  opt.verify = o1 & 0x20;
  opt.silhouette_mask = o1 & 0x40;
  opt.removal = (o1 & 0x80) ? ClutterRemoval::Fresh : ClutterRemoval::Cumulative;
  opt.top_k = 1 + o2 % 5;
  opt.verify_rotations = 1 + (o2 >> 3) % 4;
  opt.depth_gate = !(o2 & 0x20);
  opt.output_best = o2 & 0x40;
  opt.converge_fraction = (o2 & 0x80) ? 0.05 : 0.0;

  DepthImage depth;
  if (png) {
    const std::string path = scratchDir() + "/depth.png";
    writeFile(path, std::string(reinterpret_cast<const char*>(in.rest()), in.remaining()));
    try {
      depth = bop::readDepthPng(path, (kmode & 8) ? 0.1 : 1.0);
    }
    catch (const Error&) {
      return 0;
    }
    if (depth.width < 1 || depth.height < 1 || depth.data.size() != std::size_t(depth.width) * depth.height)
      finding("readDepthPng returned a " + std::to_string(depth.width) + "x" + std::to_string(depth.height) +
              " image with " + std::to_string(depth.data.size()) + " values");
    for (float z : depth.data)
      if (!(z >= 0) || !std::isfinite(z))
        finding("readDepthPng returned a negative or non-finite depth");
    if (depth.width > kMaxSide || depth.height > kMaxSide)
      return 0; // decoded fine; too large to register within the time budget
    w = depth.width;
    h = depth.height;
  }
  else {
    depth = DepthImage(w, h, 0.f);
    const std::size_t n = in.remaining() / (float_depth ? 4 : 2);
    const std::uint8_t* p = in.rest();
    for (std::size_t i = 0; n > 0 && i < depth.data.size(); ++i) { // tiled over the image
      const std::uint8_t* q = p + (i % n) * (float_depth ? 4 : 2);
      if (float_depth)
        std::memcpy(&depth.data[i], q, 4);
      else
        depth.data[i] = float((q[0] | (q[1] << 8)) * 1e-3);
    }
  }

  Intrinsics K;
  K.width = (kmode & 4) ? kw : w;
  K.height = (kmode & 4) ? kh : h;
  K.fx = (kmode & 1) ? fx : fx * w;
  K.fy = (kmode & 1) ? fy : fy * h;
  K.cx = (kmode & 1) ? cx : cx * w;
  K.cy = (kmode & 1) ? cy : cy * h;
  K.pixel_center = pc;

  // depthToPoints: box-sized, NaN where there is no depth, z kept as given.
  const std::vector<Eigen::Vector3f> pts = depthToPoints(depth, K, box);
  const Box c = (box.empty() ? Box{0, 0, w, h} : box).clipped(w, h);
  if (pts.size() != std::size_t(c.width) * std::size_t(c.height))
    finding("depthToPoints returned " + std::to_string(pts.size()) + " points for a " + std::to_string(c.width) + "x" +
            std::to_string(c.height) + " box");
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const float z = depth(c.x + x, c.y + y);
      const float pz = pts[std::size_t(y) * c.width + x].z();
      if ((z > 0 && std::isfinite(z)) ? pz != z : !std::isnan(pz))
        finding("depthToPoints: point z differs from the depth at a pixel");
    }

  target.estimator->setOptions(opt);
  IhfResult res;
  if (organized) {
    const std::vector<Eigen::Vector3f> all = depthToPoints(depth, K);
    res = target.estimator->estimate(PointsView::of(all, w, h), K, box);
  }
  else {
    res = target.estimator->estimate(depth, K, box);
  }
  static const bool verbose = std::getenv("HOCP_FUZZ_VERBOSE") != nullptr;
  if (verbose)
    std::fprintf(stderr, "fuzz_depth_input: %dx%d, box %d,%d %dx%d: %s (%zu iterations) %s\n", w, h, box.x, box.y,
                 box.width, box.height, res.ok ? "ok" : "not ok", res.iterations.size(), res.error.c_str());
  if (res.ok && (!res.pose.matrix().allFinite() || !std::isfinite(res.score)))
    finding("estimate returned ok with a non-finite pose or score");
  if (!res.ok && res.error.empty())
    finding("estimate returned ok = false without a reason");
  return 0;
}

} // namespace hocp::fuzz
