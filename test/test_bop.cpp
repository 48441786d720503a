// BOP reader/writer: the real LM-O files, round trips, and clear errors on bad files.
#include <hocp/eval/bop.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>

using namespace hocp;
using hocp::test::errorOf;
namespace fs = std::filesystem;

namespace {
const std::string kLmo = std::string(HOCP_SHARED_DATA) + "/lmo";

std::string scratchDir(const std::string& name)
{
  const fs::path p = fs::path(testing::TempDir()) / ("hocp_bop_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

void writeText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }
} // namespace

TEST(Bop, ReadsLmoModelsInfoInMetres)
{
  const auto info = bop::readModelsInfo(kLmo + "/models/models_info.json");
  ASSERT_EQ(info.size(), 8u);
  EXPECT_NEAR(info.at(1).diameter, 0.102099, 1e-9);
  EXPECT_TRUE(info.at(10).symmetric); // eggbox
  EXPECT_TRUE(info.at(11).symmetric); // glue
  EXPECT_FALSE(info.at(8).symmetric); // driller
  EXPECT_NEAR(info.at(1).min.x(), -0.0379343, 1e-9);
}

TEST(Bop, ReadsLmoSceneWithPosesInMetres)
{
  const auto scenes = bop::readSplit(kLmo, "test");
  ASSERT_EQ(scenes.size(), 1u);
  const auto& s = scenes[0];
  EXPECT_EQ(s.scene_id, 2);
  EXPECT_EQ(s.frames.size(), 100u);
  const auto& f = s.frames.at(3);
  ASSERT_EQ(f.gt.size(), f.info.size());
  EXPECT_EQ(f.gt[0].obj_id, 1);
  // scene_gt.json: cam_t_m2c = [161.68945982, -113.74032768, 1112.83112737] mm.
  EXPECT_NEAR(f.gt[0].pose.translation().x(), 0.16168945982, 1e-12);
  EXPECT_NEAR(f.gt[0].pose.translation().z(), 1.11283112737, 1e-12);
  // The stored matrix has 8 digits; the reader makes it exactly orthonormal.
  EXPECT_NEAR(f.gt[0].pose.linear()(0, 1), 0.47867615, 1e-3);
  EXPECT_NEAR(f.gt[0].pose.linear().determinant(), 1.0, 1e-12);
  EXPECT_NEAR(f.K.fx, 572.4114, 1e-9);
  EXPECT_EQ(f.info[0].bbox_obj.x, 388);
  EXPECT_EQ(f.info[0].px_count_all, 1127);
  EXPECT_EQ(bop::depthPath(s, 3), s.dir + "/depth/000003.png");
  EXPECT_EQ(bop::maskPath(s, 3, 2, true), s.dir + "/mask_visib/000003_000002.png");
}

TEST(Bop, SceneRoundTrip)
{
  const auto src = bop::readScene(kLmo + "/test/000002");
  bop::Scene copy = src;
  copy.dir = scratchDir("roundtrip") + "/000002";
  bop::writeScene(copy);
  const auto back = bop::readScene(copy.dir);
  ASSERT_EQ(back.frames.size(), src.frames.size());
  for (const auto& [id, f] : src.frames) {
    const auto& g = back.frames.at(id);
    ASSERT_EQ(g.gt.size(), f.gt.size());
    for (std::size_t k = 0; k < f.gt.size(); ++k) {
      EXPECT_TRUE(g.gt[k].pose.isApprox(f.gt[k].pose, 1e-9));
      EXPECT_EQ(g.info[k].bbox_obj.width, f.info[k].bbox_obj.width);
      EXPECT_DOUBLE_EQ(g.info[k].visib_fract, f.info[k].visib_fract);
    }
  }
  // A frame without instances (the object out of view) reads back empty, beside the others.
  const int emptied = src.frames.begin()->first, kept = std::next(src.frames.begin())->first;
  copy.frames.at(emptied).gt.clear();
  copy.frames.at(emptied).info.clear();
  bop::writeScene(copy);
  const auto with_empty = bop::readScene(copy.dir);
  EXPECT_TRUE(with_empty.frames.at(emptied).gt.empty());
  ASSERT_FALSE(src.frames.at(kept).info.empty());
  EXPECT_EQ(with_empty.frames.at(kept).info.size(), src.frames.at(kept).info.size());
}

TEST(Bop, DepthPngRoundTripInMillimetres)
{
  const std::string dir = scratchDir("depth");
  DepthImage d(8, 4, 0.f);
  d(1, 1) = 0.4567f; // 456.7 mm -> 457 mm
  d(2, 3) = 1.2f;
  const std::string path = dir + "/000001.png";
  bop::writeDepthPng(path, d);
  const DepthImage r = bop::readDepthPng(path, 1.0, 8, 4);
  EXPECT_FLOAT_EQ(r(1, 1), 0.457f);
  EXPECT_FLOAT_EQ(r(2, 3), 1.2f);
  EXPECT_EQ(r(0, 0), 0.f);
  const DepthImage scaled = bop::readDepthPng(path, 0.1); // depth_scale 0.1: value is 0.1 mm
  EXPECT_NEAR(scaled(2, 3), 0.12f, 1e-7);
  EXPECT_THROW(bop::readDepthPng(path, 1.0, 640, 480), Error); // wrong size
  EXPECT_THROW(bop::readDepthPng(dir + "/missing.png"), Error);
  // An 8-bit mask is not a depth image.
  Image<std::uint8_t> mask(8, 4, 1);
  bop::writeMaskPng(dir + "/mask.png", mask);
  EXPECT_THROW(bop::readDepthPng(dir + "/mask.png"), Error);
  // No temporary files are left behind.
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(Bop, BadFilesNameTheProblem)
{
  const std::string dir = scratchDir("bad") + "/000001";
  fs::create_directories(dir);
  writeText(dir + "/scene_camera.json", "{\"1\": {\"cam_K\": [1,0,0,0,1,0,0,0,1]}}");
  writeText(dir + "/scene_gt.json", "{\"1\": [ {\"obj_id\": 1} ]"); // truncated JSON
  try {
    bop::readScene(dir);
    FAIL() << "malformed JSON must be refused";
  }
  catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("scene_gt.json"), std::string::npos) << e.what();
  }
  writeText(dir + "/scene_gt.json", "{\"1\": [ {\"obj_id\": 1} ]}"); // missing keys
  try {
    bop::readScene(dir);
    FAIL() << "missing keys must be refused";
  }
  catch (const Error& e) {
    // cam_K above is absurd (f = 1 px for 640 px) or cam_R_m2c is missing: either is named.
    const std::string msg = e.what();
    EXPECT_TRUE(msg.find("cam_R_m2c") != std::string::npos || msg.find("intrinsics") != std::string::npos) << msg;
  }
  writeText(dir + "/scene_camera.json", "{\"2\": {\"cam_K\": [572,0,320,0,572,240,0,0,1]}}");
  EXPECT_THROW(bop::readScene(dir), Error); // image 1 has no camera
  EXPECT_THROW(bop::readModelsInfo(dir + "/nothing.json"), Error);
  writeText(dir + "/models_info.json", "{\"x1\": {\"diameter\": 5}}");
  EXPECT_THROW(bop::readModelsInfo(dir + "/models_info.json"), Error);
}

namespace {

/** A one-frame scene folder `dir/000001` (640x480 camera) whose depth PNG is written by
 *  the caller; returns the scene as readScene gives it. */
bop::Scene oneFrameScene(const std::string& root)
{
  const std::string dir = root + "/000001";
  fs::create_directories(dir + "/depth");
  writeText(dir + "/scene_camera.json", "{\"0\": {\"cam_K\": [572,0,320,0,572,240,0,0,1]}}");
  writeText(dir + "/scene_gt.json",
            "{\"0\": [{\"obj_id\": 1, \"cam_R_m2c\": [1,0,0,0,1,0,0,0,1], \"cam_t_m2c\": [0,0,800]}]}");
  return bop::readScene(dir);
}

bool has(const std::string& msg, const std::string& part) { return msg.find(part) != std::string::npos; }

/** The first 33 bytes of a PNG: signature and IHDR (what checkDepthFiles reads). */
void writePngHeader(const std::string& path, std::uint32_t w, std::uint32_t h, int bit_depth, int colour)
{
  std::string b("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR", 16);
  for (std::uint32_t v : {w, h})
    for (int k = 3; k >= 0; --k)
      b.push_back(char((v >> (8 * k)) & 0xff));
  b += std::string{char(bit_depth), char(colour), 0, 0, 0, 0, 0, 0, 0};
  writeText(path, b);
}

} // namespace

TEST(Bop, DepthFilesAreCheckedAgainstTheSceneAndCamera)
{
  const bop::Scene scene = oneFrameScene(scratchDir("depth_files"));
  const std::string png = bop::depthPath(scene, 0);
  const std::string entry = "scene_gt.json [0]";

  // The image listed in scene_gt.json has no depth PNG.
  std::string msg = errorOf([&] { bop::checkDepthFiles(scene); });
  EXPECT_TRUE(has(msg, entry) && has(msg, png) && has(msg, "does not exist")) << msg;
  msg = errorOf([&] { bop::readFrameDepth(scene, 0); });
  EXPECT_TRUE(has(msg, entry) && has(msg, "does not exist")) << msg;

  // 8-bit grey (a mask) and 8-bit RGB: the type is read from the header and named.
  bop::writeMaskPng(png, Image<std::uint8_t>(640, 480, 1));
  msg = errorOf([&] { bop::checkDepthFiles(scene); });
  EXPECT_TRUE(has(msg, png) && has(msg, "16-bit single-channel") && has(msg, "8-bit grey")) << msg;
  writePngHeader(png, 640, 480, 8, 2);
  msg = errorOf([&] { bop::checkDepthFiles(scene); });
  EXPECT_TRUE(has(msg, "8-bit RGB")) << msg;

  // 16-bit, but not the camera's 640x480.
  bop::writeDepthPng(png, DepthImage(320, 240, 0.8f));
  msg = errorOf([&] { bop::checkDepthFiles(scene); });
  EXPECT_TRUE(has(msg, png) && has(msg, "320x240") && has(msg, "640x480")) << msg;
  writePngHeader(png, 0xffffffffu, 480, 16, 0); // a header claiming 4 billion columns
  msg = errorOf([&] { bop::checkDepthFiles(scene); });
  EXPECT_TRUE(has(msg, png) && has(msg, "claims a size")) << msg;

  // Not a PNG at all.
  writeText(png, "{\"not\": \"a png\"}");
  msg = errorOf([&] { bop::checkDepthFiles(scene); });
  EXPECT_TRUE(has(msg, png) && has(msg, "not a PNG")) << msg;

  // A right one passes and reads back in metres; an image the scene does not list is named.
  bop::writeDepthPng(png, DepthImage(640, 480, 0.8f));
  EXPECT_NO_THROW(bop::checkDepthFiles(scene));
  const DepthImage d = bop::readFrameDepth(scene, 0);
  ASSERT_EQ(d.width, 640);
  EXPECT_FLOAT_EQ(d(10, 10), 0.8f);
  msg = errorOf([&] { bop::checkDepthFiles(scene, {7}); });
  EXPECT_TRUE(has(msg, "scene_gt.json") && has(msg, "no image 7")) << msg;
}

TEST(Bop, ModelDiameterInAnotherUnitIsNamed)
{
  // models_info says 170 mm; the mesh read as millimetres measures:
  EXPECT_NO_THROW(bop::checkModelDiameter("obj_000001.ply", 0.17, "models_info.json", 0.17));
  EXPECT_NO_THROW(bop::checkModelDiameter("obj_000001.ply", 0.17 * 1.9, "models_info.json", 0.17));
  EXPECT_NO_THROW(bop::checkModelDiameter("obj_000001.ply", 0.17 * 0.55, "models_info.json", 0.17));
  // 0.17 "mm": a file in metres.
  std::string msg = errorOf([] { bop::checkModelDiameter("m/obj_000001.ply", 0.17e-3, "m/models_info.json", 0.17); });
  EXPECT_TRUE(has(msg, "m/obj_000001.ply") && has(msg, "m/models_info.json") && has(msg, "metres")) << msg;
  EXPECT_FALSE(has(msg, "centimetres")) << msg;
  // 17 "mm": centimetres.
  msg = errorOf([] { bop::checkModelDiameter("obj_000001.ply", 0.017, "models_info.json", 0.17); });
  EXPECT_TRUE(has(msg, "centimetres")) << msg;
  // 170 m: micrometres, or a models_info.json in metres.
  msg = errorOf([] { bop::checkModelDiameter("obj_000001.ply", 170.0, "models_info.json", 0.17); });
  EXPECT_TRUE(has(msg, "micrometres")) << msg;
  // Three times too big is no unit: another object.
  msg = errorOf([] { bop::checkModelDiameter("obj_000001.ply", 0.51, "models_info.json", 0.17); });
  EXPECT_TRUE(has(msg, "not look like the same object")) << msg;
}

TEST(Bop, MalformedAndIncompleteSceneFilesNameFileAndKey)
{
  const std::string root = scratchDir("scene_keys");
  oneFrameScene(root);
  const std::string dir = root + "/000001";
  const std::string gt = dir + "/scene_gt.json";
  writeText(gt, "{\"0\": [{\"obj_id\": 1, \"cam_R_m2c\": [1,0,0,0,1,0,0,0,1]");
  std::string msg = errorOf([&] { bop::readScene(dir); });
  EXPECT_TRUE(has(msg, gt) && has(msg, "not valid JSON")) << msg;
  writeText(gt, "{\"0\": [{\"obj_id\": 1, \"cam_R_m2c\": [1,0,0,0,1,0,0,0,1]}]}");
  msg = errorOf([&] { bop::readScene(dir); });
  EXPECT_TRUE(has(msg, gt + " [0]") && has(msg, "missing key 'cam_t_m2c'")) << msg;
  writeText(gt, "{\"0\": [{\"obj_id\": \"one\", \"cam_R_m2c\": [1,0,0,0,1,0,0,0,1], \"cam_t_m2c\": [0,0,1]}]}");
  msg = errorOf([&] { bop::readScene(dir); });
  EXPECT_TRUE(has(msg, gt + " [0]") && has(msg, "'obj_id'") && has(msg, "wrong type")) << msg;
  writeText(dir + "/scene_camera.json", "{\"0\": {\"depth_scale\": 1}}");
  writeText(gt, "{\"0\": []}");
  msg = errorOf([&] { bop::readScene(dir); });
  EXPECT_TRUE(has(msg, "scene_camera.json [0]") && has(msg, "missing key 'cam_K'")) << msg;
}
