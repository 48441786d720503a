// Replays the fuzzers' inputs with the normal build: every file of fuzz/regressions/<target>/
// (inputs that crashed a fuzzer before the fix that the file name mentions) and of the seed
// corpus fuzz/corpus/<target>/, through the same entry functions the libFuzzer mains call
// (fuzz/fuzz_entries.h). An entry lets only the promised errors pass; anything else is a
// thrown exception here (or an abort with "FUZZ FINDING" on stderr).
#include "fuzz_entries.h"

#include <hocp/eval/bop.h>
#include <hocp/ml/forest_io.h>
#include <hocp/ml/mean_shift.h>
#include <hocp/registration/ihf.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using Entry = int (*)(const std::uint8_t*, std::size_t);

std::vector<fs::path> inputsIn(const fs::path& dir)
{
  std::vector<fs::path> out;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file() && e.path().filename() != "README.md")
        out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

std::string readBytes(const fs::path& p)
{
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

const fs::path kRegressions = fs::path(HOCP_FUZZ_DIR) / "regressions";

/** The forest file a fuzz_forest_load regression input stands for. */
std::string forestFile(const std::string& name)
{
  const std::string in = readBytes(kRegressions / "forest_load" / name);
  return hocp::fuzz::forestFileFromInput(reinterpret_cast<const std::uint8_t*>(in.data()), in.size());
}

/** Replays fuzz/regressions/<target> and fuzz/corpus/<target>.*/
void replay(const std::string& target, Entry entry)
{
  const fs::path root = HOCP_FUZZ_DIR;
  const auto regressions = inputsIn(root / "regressions" / target);
  const auto seeds = inputsIn(root / "corpus" / target);
  ASSERT_FALSE(seeds.empty()) << "no seed inputs in " << (root / "corpus" / target);
  EXPECT_TRUE(fs::is_directory(root / "regressions" / target));
  std::vector<fs::path> all = regressions;
  all.insert(all.end(), seeds.begin(), seeds.end());
  for (const auto& p : all) {
    SCOPED_TRACE(p.string());
    const std::string bytes = readBytes(p);
    EXPECT_NO_THROW(EXPECT_EQ(entry(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), 0));
  }
  std::printf("[ fuzz     ] %s: %zu regression input(s), %zu seed(s)\n", target.c_str(), regressions.size(),
              seeds.size());
}

} // namespace

TEST(FuzzRegressions, ForestLoad) { replay("forest_load", hocp::fuzz::fuzzForestLoad); }
TEST(FuzzRegressions, BopReader) { replay("bop_reader", hocp::fuzz::fuzzBopReader); }
TEST(FuzzRegressions, DepthInput) { replay("depth_input", hocp::fuzz::fuzzDepthInput); }

// The forest seed is what the loader and IhfModel::load accept.
TEST(FuzzRegressions, SeedForestLoads)
{
  const std::string file = hocp::fuzz::makeSeedForestFile();
  hocp::ml::HoughForest forest;
  EXPECT_NO_THROW(hocp::ml::loadForestFromBytes(file, "seed", forest));
  EXPECT_EQ(forest.trees().size(), 1u);
  EXPECT_EQ(hocp::fuzz::forestPayload(file).size(), file.size() - 28);
}

// The fixes behind the regression inputs, checked without sanitizers: the inputs once ran
// into undefined behaviour that only UBSan reports, so the plain replay above would pass
// even without the fix.
TEST(FuzzRegressions, ForestDepthToleranceIsRangeChecked)
{
  hocp::ml::HoughForest forest;
  try {
    hocp::ml::loadForestFromBytes(forestFile("eps_float_cast_overflow"), "eps", forest);
    FAIL() << "a depth tolerance of 1.4e17 cells was accepted";
  }
  catch (const hocp::Error& e) {
    EXPECT_NE(std::string(e.what()).find("depth tolerance"), std::string::npos) << e.what();
  }
}

TEST(FuzzRegressions, ForestHeaderNumbersAreRangeChecked)
{
  const fs::path path = fs::path(hocp::fuzz::scratchDir()) / "header_N_1e20.ihf";
  std::ofstream(path, std::ios::binary) << forestFile("header_N_1e20");
  try {
    hocp::IhfModel::load(path.string());
    FAIL() << "N = 1e20 was accepted";
  }
  catch (const hocp::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'N' is out of range"), std::string::npos) << e.what();
  }
}

TEST(FuzzRegressions, BopIntegersAreRangeChecked)
{
  for (const char* name : {"obj_id_1e20", "bbox_1e10"}) {
    SCOPED_TRACE(name);
    const std::string in = readBytes(kRegressions / "bop_reader" / name);
    const size_t sep1 = in.find('#'), sep2 = in.find('#', sep1 + 1);
    const fs::path scene = fs::path(hocp::fuzz::scratchDir()) / name / "000001";
    fs::create_directories(scene);
    std::ofstream(scene / "scene_gt.json") << in.substr(1, sep1 - 1);
    std::ofstream(scene / "scene_camera.json") << in.substr(sep1 + 1, sep2 - sep1 - 1);
    if (sep2 != std::string::npos)
      std::ofstream(scene / "scene_gt_info.json") << in.substr(sep2 + 1);
    try {
      hocp::bop::readScene(scene.string());
      FAIL() << "an integer out of range was accepted";
    }
    catch (const hocp::Error& e) {
      EXPECT_NE(std::string(e.what()).find("out of range for an integer"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(".json"), std::string::npos) << e.what();
    }
  }
}

// regressions/depth_input/mean_shift_cell_overflow: a principal point 65536 px away and a
// tiny focal length put votes ~10^8 m from the camera, and translationModes converted their
// cell index (3.2e9) to int, undefined behaviour only UBSan sees. Such votes are now left
// out of the binning: the mode of the sane votes is found as if they were not there.
TEST(FuzzRegressions, FarVotesAreLeftOutOfTheMeanShiftCells)
{
  std::vector<Eigen::Vector3f> votes(20, Eigen::Vector3f(0.1f, -0.2f, 0.9f));
  std::vector<float> weights(votes.size(), 1.f);
  for (float far : {3e7f, -1e12f, 3.4e38f}) {
    votes.emplace_back(far, 0.f, 0.9f);
    weights.push_back(5.f); // heavier than any sane vote: it must still not win
  }
  hocp::ml::MeanShiftOptions o;
  o.sigma = 0.01;
  const auto modes = hocp::ml::translationModes(votes, weights, o);
  ASSERT_FALSE(modes.empty());
  EXPECT_LT((modes[0].position - Eigen::Vector3f(0.1f, -0.2f, 0.9f)).norm(), 1e-4f);
}
