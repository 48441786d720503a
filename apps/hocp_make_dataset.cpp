// hocp_make_dataset: renders the benchmark dataset (BOP format) from a BOP source with real
// poses and intrinsics: all objects + table + distractors + Kinect v1 sensor model.
// See doc/dataset.md.
#include <hocp/eval/make_dataset.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

const char* kUsage =
    "usage: hocp_make_dataset --src BOP_ROOT --out DIR [options]\n"
    "  --src DIR          BOP source dataset (e.g. ../shared/data/lmo)\n"
    "  --out DIR          output dataset root (must be empty or absent)\n"
    "  --split NAME       split folder (default test)\n"
    "  --scenes LIST      comma-separated scene ids (default: all)\n"
    "  --frames LIST      comma-separated image ids (default: all)\n"
    "  --objects LIST     object ids rendered and annotated (default: all)\n"
    "  --distractors N    distractor solids per frame (default 6; 0 = plain scene)\n"
    "  --no-table         no table plane\n"
    "  --no-sensor        clean rendered depth (no Kinect v1 model)\n"
    "  --seed N           seed of distractors and sensor noise (default 1)\n"
    "  --threads N        rendering threads (default 2)\n"
    "  --overwrite        replace the dataset in a non-empty output folder\n"
    "  --quiet            no progress output\n";

[[noreturn]] void fail(const std::string& msg)
{
  std::cerr << "hocp_make_dataset: " << msg << "\n" << kUsage;
  std::exit(2);
}

long parseInt(const std::string& s, const std::string& what)
{
  try {
    std::size_t pos = 0;
    const long v = std::stol(s, &pos);
    if (pos != s.size())
      throw std::invalid_argument(s);
    return v;
  } catch (const std::exception&) {
    fail("bad " + what + " '" + s + "' (expected an integer)");
  }
}

std::vector<int> parseList(const std::string& s, const std::string& what)
{
  std::vector<int> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty())
      out.push_back(int(parseInt(item, what)));
  if (out.empty())
    fail("empty " + what + " list");
  return out;
}

} // namespace

int main(int argc, char** argv)
{
  hocp::dataset::MakeDatasetOptions o;
  bool quiet = false;
  std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size())
        fail(a + " needs a value");
      return args[++i];
    };
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--src")
      o.src = value();
    else if (a == "--out")
      o.out = value();
    else if (a == "--split")
      o.split = value();
    else if (a == "--scenes")
      o.scenes = parseList(value(), "scene id");
    else if (a == "--frames")
      o.frames = parseList(value(), "frame id");
    else if (a == "--objects")
      o.objects = parseList(value(), "object id");
    else if (a == "--distractors") {
      const long n = parseInt(value(), "distractor count");
      if (n < 0 || n > 100)
        fail("--distractors must be in 0..100");
      o.scene.distractors.count = int(n);
    } else if (a == "--no-table")
      o.scene.table = false;
    else if (a == "--no-sensor")
      o.sensor = false;
    else if (a == "--seed") {
      const long n = parseInt(value(), "seed");
      if (n < 0)
        fail("--seed must be >= 0");
      o.seed = std::uint64_t(n);
    } else if (a == "--threads") {
      const long n = parseInt(value(), "thread count");
      if (n < 1 || n > 64)
        fail("--threads must be in 1..64");
      o.threads = int(n);
    } else if (a == "--overwrite")
      o.overwrite = true;
    else if (a == "--quiet")
      quiet = true;
    else
      fail("unknown argument '" + a + "'");
  }
  if (o.src.empty())
    fail("--src is required");
  if (o.out.empty())
    fail("--out is required");

  try {
    auto progress = [&](int done, int total, double s) {
      if (quiet)
        return;
      const double eta = done > 0 ? s / done * (total - done) : 0;
      std::fprintf(stderr, "\rframe %d/%d  %.1f s elapsed  ETA %.1f s   ", done, total, s, eta);
      if (done == total)
        std::fprintf(stderr, "\n");
      std::fflush(stderr);
    };
    const auto sum = hocp::dataset::makeDataset(o, progress);
    std::printf("wrote %d frames, %d instances, %d distractors to %s in %.1f s\n", sum.frames,
                sum.instances, sum.distractors, o.out.c_str(), sum.seconds);
  } catch (const std::exception& e) {
    std::cerr << "hocp_make_dataset: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
