// BOP reader/writer: the real LM-O files, round trips, and clear errors on bad files.
#include <hocp/eval/bop.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

using namespace hocp;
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

void writeText(const std::string& path, const std::string& text)
{
  std::ofstream(path) << text;
}
} // namespace

TEST(Bop, ReadsLmoModelsInfoInMetres)
{
  const auto info = bop::readModelsInfo(kLmo + "/models/models_info.json");
  ASSERT_EQ(info.size(), 8u);
  EXPECT_NEAR(info.at(1).diameter, 0.102099, 1e-9);
  EXPECT_TRUE(info.at(10).symmetric);  // eggbox
  EXPECT_TRUE(info.at(11).symmetric);  // glue
  EXPECT_FALSE(info.at(8).symmetric);  // driller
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
}

TEST(Bop, DepthPngRoundTripInMillimetres)
{
  const std::string dir = scratchDir("depth");
  DepthImage d(8, 4, 0.f);
  d(1, 1) = 0.4567f;  // 456.7 mm -> 457 mm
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
  writeText(dir + "/scene_gt.json", "{\"1\": [ {\"obj_id\": 1} ]");  // truncated JSON
  try {
    bop::readScene(dir);
    FAIL() << "malformed JSON must be refused";
  }
  catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("scene_gt.json"), std::string::npos) << e.what();
  }
  writeText(dir + "/scene_gt.json", "{\"1\": [ {\"obj_id\": 1} ]}");  // missing keys
  try {
    bop::readScene(dir);
    FAIL() << "missing keys must be refused";
  }
  catch (const Error& e) {
    // cam_K above is absurd (f = 1 px for 640 px) or cam_R_m2c is missing: either is named.
    const std::string msg = e.what();
    EXPECT_TRUE(msg.find("cam_R_m2c") != std::string::npos ||
                msg.find("intrinsics") != std::string::npos)
        << msg;
  }
  writeText(dir + "/scene_camera.json", "{\"2\": {\"cam_K\": [572,0,320,0,572,240,0,0,1]}}");
  EXPECT_THROW(bop::readScene(dir), Error); // image 1 has no camera
  EXPECT_THROW(bop::readModelsInfo(dir + "/nothing.json"), Error);
  writeText(dir + "/models_info.json", "{\"x1\": {\"diameter\": 5}}");
  EXPECT_THROW(bop::readModelsInfo(dir + "/models_info.json"), Error);
}
