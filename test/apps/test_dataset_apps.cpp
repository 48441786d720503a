// The apps that take a BOP dataset (hocp_bench, hocp_make_dataset, hocp_check_dataset), run
// as a user runs them on damaged copies of the two-frame dataset `test_apps --make-data`
// writes (fixture apps_data, folder bop/): each damage is refused with a non-zero exit, a
// message naming the file and what is wrong, and no output under the real names; a failing
// run leaves the results of an earlier one intact; existing outputs are not replaced
// without --overwrite.
#include "app_test_util.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

const fs::path kData = HOCP_APPS_TEST_DATA;
const std::string kBench = HOCP_BENCH_EXE, kMake = HOCP_MAKE_DATASET_EXE, kCheck = HOCP_CHECK_DATASET_EXE;

using hocp::apptest::AppRun;
using hocp::apptest::quote;
using hocp::apptest::readFile;
using hocp::apptest::run;

void writeText(const fs::path& p, const std::string& s)
{
  std::ofstream f(p, std::ios::binary);
  f << s;
  ASSERT_TRUE(bool(f)) << "cannot write " << p;
}

/** A fresh, not yet existing path in this build's test data folder (not /tmp: two builds
 *  running their tests at once must not share it). */
fs::path scratch(const std::string& name)
{
  const fs::path d = fs::path(HOCP_APPS_TEST_DATA) / "scratch" / name;
  fs::remove_all(d);
  fs::create_directories(d.parent_path());
  return d;
}

/** A copy of the fixture dataset (or of `from`). */
fs::path copyDataset(const std::string& name, const fs::path& from = kData / "bop")
{
  const fs::path d = scratch(name);
  fs::copy(from, d, fs::copy_options::recursive | fs::copy_options::copy_symlinks);
  return d;
}

const std::string kScene = "test/000001";

void replaceInFile(const fs::path& p, const std::string& from, const std::string& to)
{
  std::string s = readFile(p);
  const auto pos = s.find(from);
  ASSERT_NE(pos, std::string::npos) << from << " not in " << p;
  s.replace(pos, from.size(), to);
  writeText(p, s);
}

/** The fixture's ASCII PLY (millimetres) rewritten in metres. */
void plyToMetres(const fs::path& p)
{
  std::istringstream in(readFile(p));
  std::ostringstream out;
  std::string line;
  long vertices = 0;
  while (std::getline(in, line)) {
    out << line << '\n';
    if (line.rfind("element vertex ", 0) == 0)
      vertices = std::stol(line.substr(15));
    if (line == "end_header")
      break;
  }
  ASSERT_GT(vertices, 0);
  for (long i = 0; i < vertices && std::getline(in, line); ++i) {
    std::istringstream v(line);
    double x, y, z;
    v >> x >> y >> z;
    out << x * 1e-3 << ' ' << y * 1e-3 << ' ' << z * 1e-3 << '\n';
  }
  while (std::getline(in, line))
    out << line << '\n';
  writeText(p, out.str());
}

/** One damage of a dataset folder and the parts its error message must contain. */
struct Damage {
  std::string name;
  std::function<void(const fs::path& root)> apply;
  std::vector<std::string> message; ///< each must occur in the app's output
};

Damage malformedSceneGt()
{
  return {"malformed scene_gt.json",
          [](const fs::path& root) {
            const fs::path p = root / kScene / "scene_gt.json";
            std::string s = readFile(p);
            writeText(p, s.substr(0, s.size() / 2));
          },
          {"000001/scene_gt.json", "not valid JSON"}};
}

Damage missingKey()
{
  return {"missing key",
          [](const fs::path& root) { replaceInFile(root / kScene / "scene_gt.json", "cam_t_m2c", "cam_t"); },
          {"000001/scene_gt.json [0]", "missing key 'cam_t_m2c'"}};
}

Damage objectWithoutModel()
{
  return {"obj id without obj_N.ply",
          [](const fs::path& root) { fs::remove(root / "models/obj_000001.ply"); },
          {"models/obj_000001.ply", "does not exist"}};
}

Damage modelInMetres()
{
  return {"model in metres",
          [](const fs::path& root) { plyToMetres(root / "models/obj_000001.ply"); },
          {"models/obj_000001.ply", "models_info.json", "in metres"}};
}

Damage imageWithoutDepth()
{
  return {"image without depth PNG",
          [](const fs::path& root) { fs::remove(root / kScene / "depth/000001.png"); },
          {"scene_gt.json [1]", "depth/000001.png", "does not exist"}};
}

Damage eightBitDepth()
{
  return {"8-bit depth PNG",
          [](const fs::path& root) {
            cv::imwrite((root / kScene / "depth/000000.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)));
          },
          {"depth/000000.png", "16-bit single-channel", "8-bit grey"}};
}

Damage threeChannelDepth()
{
  return {"3-channel depth PNG",
          [](const fs::path& root) {
            cv::imwrite((root / kScene / "depth/000000.png").string(),
                        cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90)));
          },
          {"depth/000000.png", "16-bit single-channel", "8-bit RGB"}};
}

Damage wrongSizeDepth()
{
  return {"depth of the wrong size",
          [](const fs::path& root) {
            cv::imwrite((root / kScene / "depth/000001.png").string(), cv::Mat(240, 320, CV_16UC1, cv::Scalar(800)));
          },
          {"depth/000001.png", "320x240", "640x480"}};
}

std::vector<Damage> jsonAndModelDamages()
{
  return {malformedSceneGt(), missingKey(), objectWithoutModel(), modelInMetres()};
}

std::vector<Damage> depthDamages()
{
  return {imageWithoutDepth(), eightBitDepth(), threeChannelDepth(), wrongSizeDepth()};
}

void expectMessage(const AppRun& r, const Damage& d)
{
  EXPECT_NE(r.rc, 0) << d.name << ":\n" << r.out;
  EXPECT_NE(r.rc, -1) << d.name << ": the app did not exit normally:\n" << r.out;
  for (const auto& part : d.message)
    EXPECT_NE(r.out.find(part), std::string::npos) << d.name << ": the message does not say '" << part << "':\n"
                                                   << r.out;
}

/** Every file under dir (relative paths), to compare folders before and after a run. */
std::vector<std::pair<std::string, std::string>> snapshot(const fs::path& dir)
{
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && !e.is_symlink())
      out.emplace_back(fs::relative(e.path(), dir).string(), readFile(e.path()));
  std::sort(out.begin(), out.end());
  return out;
}

void expectNoTemporaries(const fs::path& dir)
{
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    EXPECT_EQ(n.find(".tmp"), std::string::npos) << e.path();
    EXPECT_EQ(n.find(".partial"), std::string::npos) << e.path();
  }
}

/** The fixture with an RGB image per frame: hocp_check_dataset's source. */
fs::path sourceWithRgb(const std::string& name)
{
  const fs::path src = copyDataset(name);
  fs::create_directories(src / kScene / "rgb");
  for (const char* im : {"000000.png", "000001.png"})
    cv::imwrite((src / kScene / "rgb" / im).string(), cv::Mat(480, 640, CV_8UC3, cv::Scalar(40, 80, 120)));
  return src;
}

/** hocp_make_dataset's clean, plain render of `src` into a fresh folder. */
fs::path makeDataset(const fs::path& src, const std::string& name)
{
  const fs::path out = scratch(name);
  const AppRun r = run(kMake, {"--src", src.string(), "--out", out.string(), "--distractors", "0", "--no-sensor",
                               "--threads", "1", "--quiet"});
  EXPECT_EQ(r.rc, 0) << r.out;
  return out;
}

} // namespace

TEST(BenchApp, DamagedDatasetsAreRefusedWithTheFileAndNoResults)
{
  std::vector<Damage> cases = jsonAndModelDamages();
  for (auto& d : depthDamages())
    cases.push_back(d);
  // models_eval holds the meshes of the error metric: a wrong unit there is named as well.
  cases.push_back({"eval model in metres",
                   [](const fs::path& root) { plyToMetres(root / "models_eval/obj_000001.ply"); },
                   {"models_eval/obj_000001.ply", "in metres"}});
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Damage& d = cases[i];
    const fs::path data = copyDataset("bench_case" + std::to_string(i));
    d.apply(data);
    const fs::path out = scratch("bench_case_out" + std::to_string(i));
    const AppRun r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp"});
    expectMessage(r, d);
    EXPECT_FALSE(fs::exists(out)) << d.name << ": a failed run left " << out;
  }
}

TEST(BenchApp, AFailingSecondMethodLeavesTheOldResultsIntact)
{
  const fs::path data = kData / "bop";
  const fs::path out = scratch("bench_keep");
  AppRun r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp"});
  ASSERT_EQ(r.rc, 0) << r.out;
  ASSERT_TRUE(fs::exists(out / "summary.json"));
  ASSERT_TRUE(fs::exists(out / "icp.csv"));
  const auto before = snapshot(out);

  // Without --overwrite the folder is refused.
  r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp"});
  EXPECT_NE(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("--overwrite"), std::string::npos) << r.out;
  EXPECT_TRUE(snapshot(out) == before);

  // The second method's forest is damaged (cut in half): the run fails naming it, before
  // writing anything, and the old results are as they were.
  const fs::path forests = scratch("bench_keep_forests");
  fs::create_directories(forests);
  const std::string forest = readFile(kData / "forest.ihf");
  ASSERT_GT(forest.size(), 100u);
  writeText(forests / "obj_000001.ihf", forest.substr(0, forest.size() / 2));
  r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp,ihf", "--forests",
                   forests.string(), "--overwrite", "--overlays", "1"});
  EXPECT_NE(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("obj_000001.ihf"), std::string::npos) << r.out;
  EXPECT_TRUE(snapshot(out) == before) << "a failed run changed the results of the earlier one";
  EXPECT_FALSE(fs::exists(out / "ihf.csv"));
  EXPECT_FALSE(fs::exists(out / "overlays"));
  expectNoTemporaries(out);

  // With a good forest the new set replaces the old one whole.
  writeText(forests / "obj_000001.ihf", forest);
  r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp,ihf", "--forests",
                   forests.string(), "--overwrite", "--overlays", "1"});
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_TRUE(fs::exists(out / "ihf.csv"));
  EXPECT_TRUE(fs::exists(out / "icp.csv"));
  EXPECT_TRUE(fs::exists(out / "overlays/ihf_scene1_im0_obj1.png"));
  EXPECT_NE(readFile(out / "summary.json").find("\"ihf\""), std::string::npos);
  EXPECT_NE(readFile(out / "command.txt").find("icp,ihf"), std::string::npos);
  expectNoTemporaries(out);
}

// While one hocp_bench writes a folder (here: the test holds its lock, as a running bench
// does), another is refused before it reads or changes anything there, --overwrite,
// --resume and --merge included; once the lock is free the folder is usable again.
TEST(BenchApp, AFolderAnotherRunWritesIsLeftAlone)
{
  const fs::path data = kData / "bop";
  const fs::path out = scratch("bench_locked");
  AppRun r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp"});
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto before = snapshot(out);
  const int fd = ::open(out.c_str(), O_RDONLY | O_DIRECTORY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  for (const std::vector<std::string>& extra : std::vector<std::vector<std::string>>{{"--overwrite"}, {"--resume"}}) {
    std::vector<std::string> args{"--dataset", data.string(), "--out", out.string(), "--methods", "icp"};
    args.insert(args.end(), extra.begin(), extra.end());
    r = run(kBench, args);
    EXPECT_NE(r.rc, 0) << r.out;
    EXPECT_NE(r.out.find("another hocp_bench is writing to"), std::string::npos) << r.out;
    EXPECT_TRUE(snapshot(out) == before);
  }
  r = run(kBench, {"--merge", out.string(), scratch("bench_locked_shard").string(), "--overwrite"});
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("another hocp_bench is writing to"), std::string::npos) << r.out;
  EXPECT_TRUE(snapshot(out) == before);
  ::close(fd);
  r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp", "--overwrite"});
  EXPECT_EQ(r.rc, 0) << r.out;
  // A new folder that a refused run created is not left behind.
  const fs::path fresh = scratch("bench_locked_fresh");
  r = run(kBench, {"--dataset", data.string(), "--out", fresh.string(), "--methods", "nope"});
  EXPECT_NE(r.rc, 0);
  EXPECT_FALSE(fs::exists(fresh));
}

TEST(MakeDatasetApp, DamagedSourcesAreRefusedWithTheFileAndNoDataset)
{
  // hocp_make_dataset reads the source's annotations and models, not its depth images.
  const std::vector<Damage> cases = jsonAndModelDamages();
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Damage& d = cases[i];
    const fs::path src = copyDataset("make_case" + std::to_string(i));
    d.apply(src);
    const fs::path out = scratch("make_case_out" + std::to_string(i));
    const AppRun r = run(kMake, {"--src", src.string(), "--out", out.string(), "--distractors", "0", "--no-sensor",
                                 "--threads", "1", "--quiet"});
    expectMessage(r, d);
    EXPECT_FALSE(fs::exists(out)) << d.name << ": a failed run left " << out;
  }
}

TEST(MakeDatasetApp, AFailedOverwriteKeepsTheOldDataset)
{
  const fs::path src = copyDataset("make_keep_src");
  const fs::path out = makeDataset(src, "make_keep");
  ASSERT_TRUE(fs::exists(out / kScene / "depth/000001.png"));
  ASSERT_TRUE(fs::exists(out / kScene / "mask_visib/000000_000000.png"));
  const auto before = snapshot(out);

  // Without --overwrite: refused.
  AppRun r = run(kMake, {"--src", src.string(), "--out", out.string(), "--quiet"});
  EXPECT_NE(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("--overwrite"), std::string::npos) << r.out;
  EXPECT_TRUE(snapshot(out) == before);

  // The source's model is now in metres: --overwrite fails and the old dataset stays.
  plyToMetres(src / "models/obj_000001.ply");
  r = run(kMake, {"--src", src.string(), "--out", out.string(), "--overwrite", "--quiet"});
  EXPECT_NE(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("in metres"), std::string::npos) << r.out;
  EXPECT_TRUE(snapshot(out) == before) << "a failed run changed the old dataset";
  expectNoTemporaries(out);
}

TEST(CheckDatasetApp, DamagedInputsAreRefusedWithTheFileAndNoOutput)
{
  const fs::path good_src = sourceWithRgb("check_good_src");
  const fs::path good_dataset = makeDataset(good_src, "check_good_dataset");
  // Annotations and models are read from the source, depth images from the dataset.
  struct Case {
    Damage damage;
    bool in_source;
  };
  std::vector<Case> cases;
  for (auto& d : jsonAndModelDamages())
    cases.push_back({d, true});
  for (auto& d : depthDamages())
    cases.push_back({d, false});
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Damage& d = cases[i].damage;
    fs::path src = good_src, data = good_dataset;
    if (cases[i].in_source)
      src = copyDataset("check_case_src" + std::to_string(i), good_src);
    else
      data = copyDataset("check_case_data" + std::to_string(i), good_dataset);
    d.apply(cases[i].in_source ? src : data);
    const fs::path out = scratch("check_case_out" + std::to_string(i));
    const AppRun r = run(kCheck, {"--src", src.string(), "--dataset", data.string(), "--out", out.string()});
    expectMessage(r, d);
    EXPECT_FALSE(fs::exists(out)) << d.name << ": a failed run left " << out;
  }
}

TEST(CheckDatasetApp, RefusesToOverwriteItsOutputsWithoutOverwrite)
{
  const fs::path src = sourceWithRgb("check_ow_src");
  const fs::path data = makeDataset(src, "check_ow_dataset");
  const fs::path out = scratch("check_ow_out");
  AppRun r = run(kCheck, {"--src", src.string(), "--dataset", data.string(), "--out", out.string(), "--no-variants"});
  ASSERT_EQ(r.rc, 0) << r.out;
  const fs::path overlay = out / "overlay_000001_000000.png", depth = out / "depth_000001_000001.png";
  for (const fs::path& p : {overlay, depth}) {
    const cv::Mat m = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(m.empty()) << p;
    EXPECT_EQ(m.cols, 640);
    EXPECT_EQ(m.rows, 480);
    EXPECT_EQ(m.channels(), 3);
  }
  // The depth view shows the rendered object and table in grey, not only "no depth" red.
  {
    const cv::Mat m = cv::imread(depth.string(), cv::IMREAD_COLOR);
    int grey = 0;
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const cv::Vec3b p = m.at<cv::Vec3b>(y, x);
        grey += p[0] == p[1] && p[1] == p[2];
      }
    EXPECT_GT(grey, 640 * 480 / 4);
  }
  expectNoTemporaries(out);

  // A second run is refused before any work, naming the file, and changes nothing.
  writeText(overlay, "an earlier overlay");
  const auto before = snapshot(out);
  r = run(kCheck, {"--src", src.string(), "--dataset", data.string(), "--out", out.string(), "--no-variants"});
  EXPECT_NE(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("overlay_000001_000000.png"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--overwrite"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("reference (BOP"), std::string::npos) << "it ran before refusing:\n" << r.out;
  EXPECT_TRUE(snapshot(out) == before);

  // With --overwrite it replaces them.
  r = run(kCheck,
          {"--src", src.string(), "--dataset", data.string(), "--out", out.string(), "--no-variants", "--overwrite"});
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_FALSE(cv::imread(overlay.string(), cv::IMREAD_COLOR).empty());
  expectNoTemporaries(out);
}

namespace {

/** The lines of a file that hold one of `keys` (the figures of summary.json, say). */
std::string linesWith(const std::string& text, std::initializer_list<const char*> keys)
{
  std::string out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    for (const char* k : keys)
      if (line.find(k) != std::string::npos) {
        out += line + "\n";
        break;
      }
  return out;
}

/** records.jsonl without the times (the one figure two runs never share). */
/** The records with every time taken out: "seconds", and of "stages" only the names. */
std::string recordsWithoutTimes(const fs::path& p)
{
  std::string out;
  std::istringstream in(readFile(p));
  for (std::string line; std::getline(in, line);) {
    nlohmann::ordered_json j = nlohmann::ordered_json::parse(line);
    j.erase("seconds");
    if (j.contains("stages"))
      for (auto& stage : j["stages"])
        stage = stage.at(0);
    out += j.dump() + "\n";
  }
  return out;
}

/** The fixture's forest as a --forests folder (obj_000001.ihf: the dataset's object). */
fs::path forestsFolder()
{
  const fs::path dir = kData / "forests";
  fs::create_directories(dir);
  fs::copy_file(kData / "forest.ihf", dir / "obj_000001.ihf", fs::copy_options::overwrite_existing);
  return dir;
}

} // namespace

// Two shards of the fixture's two targets, merged, give the files one run writes: the records
// byte for byte but for the times, and every figure of summary.json. The one run uses two
// jobs, so this also checks that parallel targets do not change any result.
TEST(BenchApp, MergedShardsEqualOneRunWithTwoJobs)
{
  const fs::path data = kData / "bop";
  // fpfh-sac+icp runs under the bench's lock (std::rand), beside the others' threads;
  // cv-ppf and cv-ppf+pcl-icp share one OpenCV detector across the threads (a coarse step,
  // which trains in a second: what is checked is that the records do not change).
  const std::string methods =
      "icp,ihf,ihf:verify=0:output_best=0,pcl-ppf+icp:cap=400,fpfh-sac+icp,cv-ppf:step=0.2,cv-ppf+pcl-icp:step=0.2";
  const std::string forests = forestsFolder().string();
  const fs::path one = scratch("bench_one"), s0 = scratch("bench_shard0"), s1 = scratch("bench_shard1"),
                 merged = scratch("bench_merged");
  AppRun r = run(kBench, {"--dataset", data.string(), "--out", one.string(), "--methods", methods, "--forests", forests,
                          "--jobs", "2"});
  ASSERT_EQ(r.rc, 0) << r.out;
  for (const auto& [dir, shard] : {std::pair{s0, "0/2"}, std::pair{s1, "1/2"}}) {
    r = run(kBench, {"--dataset", data.string(), "--out", dir.string(), "--methods", methods, "--forests", forests,
                     "--shard", shard});
    ASSERT_EQ(r.rc, 0) << r.out;
    EXPECT_NE(r.out.find("shard " + std::string(shard) + ": 1 of them"), std::string::npos) << r.out;
  }
  r = run(kBench, {"--merge", merged.string(), s1.string(), s0.string()});
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(recordsWithoutTimes(merged / "records.jsonl"), recordsWithoutTimes(one / "records.jsonl"));
  // The ihf records say where their time went: the forest's stages, each within the estimate.
  {
    std::istringstream in(readFile(one / "records.jsonl"));
    int with_stages = 0;
    for (std::string line; std::getline(in, line);) {
      const auto j = nlohmann::json::parse(line);
      if (j.at("method") != "ihf" || !j.at("ok").get<bool>())
        continue;
      ASSERT_TRUE(j.contains("stages")) << line;
      double sum = 0;
      std::vector<std::string> names;
      for (const auto& st : j.at("stages")) {
        names.push_back(st.at(0).get<std::string>());
        EXPECT_GE(st.at(1).get<double>(), 0.0);
        sum += st.at(1).get<double>();
      }
      EXPECT_EQ(names, (std::vector<std::string>{"input checks", "hocp features", "forest votes", "mean shift",
                                                 "verification renders", "clutter removal"}));
      EXPECT_LE(sum, j.at("seconds").get<double>() + 1e-6);
      ++with_stages;
    }
    EXPECT_GT(with_stages, 0);
  }
  // Merged on two of the methods, the records are those of the one run for them.
  const fs::path merged_two = scratch("bench_merged_two");
  r = run(kBench, {"--merge", merged_two.string(), s0.string(), s1.string(), "--methods", "ihf,icp"});
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_TRUE(fs::exists(merged_two / "ihf.csv"));
  EXPECT_FALSE(fs::exists(merged_two / "fpfh-sac+icp.csv"));
  r = run(kBench,
          {"--merge", scratch("bench_merged_bad_method").string(), s0.string(), s1.string(), "--methods", "ihf,nope"});
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("did not run method 'nope'"), std::string::npos) << r.out;
  const auto figures = {"recall", "f1_0.08", "\"targets\"", "failures"};
  EXPECT_EQ(linesWith(readFile(merged / "summary.json"), figures), linesWith(readFile(one / "summary.json"), figures));
  for (const char* f : {"summary.md", "pr_curves.png", "run.json", "command.txt", "icp.csv", "ihf.csv",
                        "ihf:verify=0:output_best=0.csv", "pcl-ppf+icp:cap=400.csv"})
    EXPECT_TRUE(fs::exists(merged / f)) << f;
  EXPECT_NE(readFile(one / "summary.md").find("2 job(s)"), std::string::npos);

  // A shard missing, the output folder among the shards, or an occupied output: refused.
  const fs::path bad = scratch("bench_merge_bad");
  r = run(kBench, {"--merge", bad.string(), s0.string()});
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("1 of 2 shards"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(bad));
  r = run(kBench, {"--merge", s0.string(), s0.string(), s1.string(), "--overwrite"});
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("also a shard folder"), std::string::npos) << r.out;
  r = run(kBench, {"--merge", merged.string(), s0.string(), s1.string()});
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--overwrite"), std::string::npos) << r.out;
}

// A stopped run (killed, out of its Slurm time) continues with --resume: the targets in its
// progress log are not estimated again, and the results equal one whole run's. The log is
// written here as the bench writes it (doc/eval.md "Stopping and resuming"): the run's
// identity, then a line per finished target with every method's record.
TEST(BenchApp, AStoppedRunResumesToTheSameResults)
{
  const fs::path data = kData / "bop";
  const std::string methods = "icp,pcl-ppf+icp:cap=400";
  const fs::path one = scratch("bench_resume_one"), stopped = scratch("bench_resume");
  AppRun r = run(kBench, {"--dataset", data.string(), "--out", one.string(), "--methods", methods});
  ASSERT_EQ(r.rc, 0) << r.out;
  expectNoTemporaries(one);

  // The stopped run: its first target finished, the second cut short while being written.
  const nlohmann::json info = nlohmann::json::parse(readFile(one / "run.json"));
  nlohmann::json header = {{"hocp_bench_progress", 1}};
  for (const char* k :
       {"dataset", "selection", "targets_total", "targets_hash", "methods", "shard", "pr_top_k", "time_reference"})
    header[k] = info.at(k);
  nlohmann::json first = {{"place", 0},
                          {"load", 0.5},
                          {"elapsed", 30.0},
                          {"session", 1},
                          {"build", "an earlier build"},
                          {"records", nlohmann::json::array()}};
  std::istringstream records(readFile(one / "records.jsonl"));
  for (std::string line; std::getline(records, line);) {
    const nlohmann::json rec = nlohmann::json::parse(line);
    if (rec.at("index") == 0)
      first["records"].push_back(rec);
  }
  ASSERT_EQ(first["records"].size(), 2u);
  fs::create_directories(stopped / ".hocp_bench.partial");
  const std::string torn = first.dump().substr(0, 100);
  writeText(stopped / ".hocp_bench.partial/progress.jsonl", header.dump() + "\n" + first.dump() + "\n" + torn);

  // Without --resume the folder is refused, naming both ways on.
  const std::vector<std::string> args{"--dataset", data.string(), "--out", stopped.string(), "--methods", methods};
  r = run(kBench, args);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.out.find("--resume"), std::string::npos) << r.out;
  // A stopped run is not merged.
  r = run(kBench, {"--merge", scratch("bench_resume_merge").string(), stopped.string()});
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("holds a stopped run"), std::string::npos) << r.out;
  // Other methods are another run.
  std::vector<std::string> other = {"--dataset", data.string(), "--out",   stopped.string(),
                                    "--methods", "icp",         "--resume"};
  r = run(kBench, other);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.out.find("another run: its methods"), std::string::npos) << r.out;

  std::vector<std::string> resume = args;
  resume.push_back("--resume");
  r = run(kBench, resume);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("1 of 2 targets finished by 1 earlier session(s)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("[1/2]"), std::string::npos) << "the finished target ran again:\n" << r.out;
  EXPECT_NE(r.out.find("[2/2]"), std::string::npos) << r.out;
  EXPECT_EQ(recordsWithoutTimes(stopped / "records.jsonl"), recordsWithoutTimes(one / "records.jsonl"));
  const auto figures = {"recall", "f1_0.08", "\"targets\"", "failures"};
  EXPECT_EQ(linesWith(readFile(stopped / "summary.json"), figures), linesWith(readFile(one / "summary.json"), figures));
  const nlohmann::json resumed = nlohmann::json::parse(readFile(stopped / "run.json"));
  EXPECT_EQ(resumed.at("sessions"), 2);
  ASSERT_EQ(resumed.at("builds").size(), 2u);
  EXPECT_EQ(resumed.at("builds")[0], "an earlier build");
  EXPECT_GE(resumed.at("wall_seconds").get<double>(), 30.0);
  expectNoTemporaries(stopped);

  // Nothing stopped there any more: --resume is refused.
  r = run(kBench, resume);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.out.find("holds no stopped run"), std::string::npos) << r.out;
}

TEST(BenchApp, FramesDepthRangeShardAndReferenceArgumentsAreChecked)
{
  const fs::path data = kData / "bop";
  const fs::path out = scratch("bench_args");
  // The fixture's frames are 0 and 1: tune frames, so there is no check frame.
  AppRun r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp", "--frames", "check"});
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.out.find("frames (check)"), std::string::npos) << r.out;
  r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp", "--depth-range", "100,200"});
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.out.find("depths (100,200 mm)"), std::string::npos) << r.out;
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"--shard", "2/2"},
                                              {"--shard", "1"},
                                              {"--depth-range", "800,700"},
                                              {"--time-reference", "ihf"},
                                              {"--jobs", "0"},
                                              {"--box-margin", "11"},
                                              {"--methods", "pcl-ppf:nope=1"},
                                              {"--methods", "ihf:nope=1"}}) {
    std::vector<std::string> a{"--dataset", data.string(), "--out", out.string()};
    if (bad[0] != "--methods")
      a.insert(a.end(), {"--methods", "icp"});
    a.insert(a.end(), bad.begin(), bad.end());
    r = run(kBench, a);
    EXPECT_NE(r.rc, 0) << bad[0] << " " << bad[1];
    EXPECT_NE(r.out.find(bad[0] == "--methods" ? "nope" : bad[0]), std::string::npos) << r.out;
  }
  // Held-back iterations need a refined pool to judge them: ihf refuses them by name.
  r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "ihf:iterate_below=0.5"});
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("iterate_below"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ihf+refine"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out));
  // The tune frames are the fixture's two.
  r = run(kBench, {"--dataset", data.string(), "--out", out.string(), "--methods", "icp", "--frames", "tune"});
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("2 targets"), std::string::npos) << r.out;
}

// --task localization: the methods that need no box get the whole image; "detect" is
// hocp_detect's detector over the target's object (the same best instance), and the
// methods that need the box are refused by name.
TEST(BenchApp, TheLocalizationTaskGivesTheWholeImageToTheMethodsThatNeedNoBox)
{
  const fs::path data = kData / "bop";
  const fs::path out = scratch("bench_localization");
  const std::string forests = forestsFolder().string();
  const std::vector<std::string> base{"--dataset", data.string(), "--out", out.string(), "--forests", forests};
  const auto with = [&](std::vector<std::string> extra) {
    extra.insert(extra.begin(), base.begin(), base.end());
    return extra;
  };
  AppRun r = run(kBench, with({"--methods", "detect", "--task", "nope"}));
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--task"), std::string::npos) << r.out;
  r = run(kBench, with({"--methods", "detect", "--task", "localization", "--box-margin", "0.1"}));
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--box-margin"), std::string::npos) << r.out;
  r = run(kBench, with({"--methods", "detect,ihf+refine", "--task", "localization"}));
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("ihf+refine needs the target's box"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out));

  r = run(kBench, with({"--methods", "detect,pcl-ppf+icp:cap=400", "--task", "localization"}));
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(readFile(out / "run.json").find("task localization (the whole image, no box)"), std::string::npos);
  const fs::path detected = scratch("bench_localization_detect");
  r = run(HOCP_DETECT_EXE, {"--forest", (kData / "forest.ihf").string(), "--dataset", data.string(), "--frames", "all",
                            "--out", detected.string()});
  ASSERT_EQ(r.rc, 0) << r.out;
  std::map<int, nlohmann::json> best; // image -> hocp_detect's most confident estimate
  std::istringstream images(readFile(detected / "records.jsonl"));
  for (std::string line; std::getline(images, line);) {
    const auto j = nlohmann::json::parse(line);
    for (const auto& e : j.at("estimates"))
      if (!best.count(j.at("im_id")) || e.at("confidence") > best[j.at("im_id")].at("confidence"))
        best[j.at("im_id").get<int>()] = e;
  }
  std::istringstream records(readFile(out / "records.jsonl"));
  int compared = 0;
  for (std::string line; std::getline(records, line);) {
    const auto rec = nlohmann::json::parse(line);
    if (rec.at("method") != "detect")
      continue;
    const int im = rec.at("im_id").get<int>();
    ASSERT_EQ(rec.at("ok").get<bool>(), best.count(im) == 1) << line;
    if (!best.count(im))
      continue;
    for (int i = 0; i < 16; ++i)
      EXPECT_NEAR(rec.at("pose")[i].get<double>(), best[im].at("pose")[i / 4][i % 4].get<double>(), 1e-9) << im;
    ++compared;
  }
  EXPECT_EQ(compared, int(best.size()));
}

// hocp_detect --dataset on the two-frame dataset: a record per image with the ground truth
// and every instance's errors, a summary whose recall the records give, and a calibration
// that is refused when the images give only one class.
TEST(DetectApp, DatasetRunWritesRecordsAndASummaryTheyGive)
{
  const fs::path out = scratch("detect_dataset");
  AppRun r = run(HOCP_DETECT_EXE, {"--forest", (kData / "forest.ihf").string(), "--dataset", (kData / "bop").string(),
                                   "--frames", "all", "--out", out.string(), "--min-confidence", "0"});
  // forest.ihf is not named obj_XXXXXX.ihf: the first forest given is object 1, the dataset's object.
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("[2/2]"), std::string::npos) << r.out; // progress, image by image
  std::istringstream records(readFile(out / "records.jsonl"));
  int images = 0, found = 0, targets = 0;
  for (std::string line; std::getline(records, line); ++images) {
    const auto j = nlohmann::json::parse(line);
    ASSERT_EQ(j.at("truth").size(), 1u);
    targets += j["truth"][0].at("visib_fract").get<double>() >= 0.1 ? 1 : 0;
    // The localization task takes the best estimate of object 1 (one instance per image).
    double best = -1, error = 1e9;
    for (const auto& e : j.at("estimates"))
      if (e.at("confidence").get<double>() > best) {
        best = e["confidence"].get<double>();
        error = e.at("errors")[0].is_null() ? 1e9 : e["errors"][0].get<double>();
      }
    found += error <= 0.1 ? 1 : 0;
  }
  EXPECT_EQ(images, 2);
  const auto summary = nlohmann::json::parse(readFile(out / "summary.json"));
  EXPECT_EQ(summary.at("targets").get<int>(), targets);
  EXPECT_DOUBLE_EQ(summary.at("localization").at("recall_0.10").get<double>(), double(found) / targets);
  // Refused before any work: an unknown --frames, and one image's flags.
  r = run(HOCP_DETECT_EXE, {"--forest", (kData / "forest.ihf").string(), "--dataset", (kData / "bop").string(),
                            "--frames", "odd", "--out", out.string(), "--overwrite"});
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--frames takes tune, check or all"), std::string::npos) << r.out;
  r = run(HOCP_DETECT_EXE, {"--forest", (kData / "forest.ihf").string(), "--dataset", (kData / "bop").string(),
                            "--depth", "d.png", "--out", out.string(), "--overwrite"});
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--depth is for one image"), std::string::npos) << r.out;
  r = run(HOCP_DETECT_EXE,
          {"--forest", (kData / "forest.ihf").string(), "--dataset", (kData / "bop").string(), "--out", out.string()});
  EXPECT_EQ(r.rc, 2) << r.out; // its records exist
  EXPECT_NE(r.out.find("exists (use --overwrite"), std::string::npos) << r.out;
}
