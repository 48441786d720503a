// hocp_make_dataset: renders the benchmark dataset (BOP format) from a BOP source with real
// poses and intrinsics: all objects + table + distractors + Kinect v1 sensor model.
// See doc/dataset.md.
#include "cli.h"

#include <hocp/eval/make_dataset.h>

#include <cmath>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

void declareFlags(hocp::cli::CommandLine& cl)
{
  cl.text("src", "DIR", "BOP source dataset (e.g. ../shared/data/lmo)")
      .text("out", "DIR", "output dataset root (must be empty or absent)")
      .text("split", "NAME", "split folder (default test)")
      .text("scenes", "LIST", "comma-separated scene ids (default: all)")
      .text("frames", "LIST", "comma-separated image ids (default: all)")
      .text("objects", "LIST", "object ids rendered and annotated (default: all)")
      .integer("distractors", "N", "distractor solids per frame, 0..100 (default 6; 0 = plain scene)")
      .flag("no-table", "no table plane")
      .flag("no-sensor", "clean rendered depth (no Kinect v1 model)")
      .integer("seed", "N", "seed of distractors and sensor noise (default 1)")
      .integer("threads", "N", "rendering threads, 1..64 (default 2)")
      .flag("overwrite", "replace the dataset in a non-empty output folder")
      .flag("quiet", "no progress output");
}

std::vector<int> parseList(const std::string& flag, const std::string& s)
{
  std::vector<int> out;
  for (const auto& item : hocp::cli::splitList(s)) {
    const double v = hocp::cli::parseNumber(flag, item);
    if (v != std::floor(v) || std::abs(v) > 1e9)
      throw hocp::cli::UsageError(flag + ": '" + item + "' is not a whole number");
    out.push_back(int(v));
  }
  if (out.empty())
    throw hocp::cli::UsageError(flag + ": an empty list");
  return out;
}

} // namespace

int main(int argc, char** argv)
{
  using hocp::cli::UsageError;
  hocp::dataset::MakeDatasetOptions o;
  bool quiet = false;
  const int parsed = hocp::cli::run("hocp_make_dataset", [&] {
    hocp::cli::CommandLine args("hocp_make_dataset",
                                "usage: hocp_make_dataset --src BOP_ROOT --out DIR [options]\n"
                                "Renders the benchmark dataset (BOP format) from a BOP source with real poses and "
                                "intrinsics: all objects, a table, distractors and the Kinect v1 sensor model "
                                "(doc/dataset.md).");
    declareFlags(args);
    if (!args.parse(argc, argv))
      return 0;
    o.src = args.required("src");
    o.out = args.required("out");
    o.split = args.str("split", o.split);
    if (args.has("scenes"))
      o.scenes = parseList("--scenes", args.str("scenes"));
    if (args.has("frames"))
      o.frames = parseList("--frames", args.str("frames"));
    if (args.has("objects"))
      o.objects = parseList("--objects", args.str("objects"));
    const long long distractors = args.integer("distractors", o.scene.distractors.count);
    if (distractors < 0 || distractors > 100)
      throw UsageError("--distractors must be in 0..100");
    o.scene.distractors.count = int(distractors);
    o.scene.table = !args.has("no-table");
    o.sensor = !args.has("no-sensor");
    const long long seed = args.integer("seed", (long long)(o.seed));
    if (seed < 0)
      throw UsageError("--seed must be >= 0");
    o.seed = std::uint64_t(seed);
    const long long threads = args.integer("threads", o.threads);
    if (threads < 1 || threads > 64)
      throw UsageError("--threads must be in 1..64");
    o.threads = int(threads);
    o.overwrite = args.has("overwrite");
    quiet = args.has("quiet");
    return -1; // go on
  });
  if (parsed != -1)
    return parsed;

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
    std::printf("wrote %d frames, %d instances, %d distractors to %s in %.1f s\n", sum.frames, sum.instances,
                sum.distractors, o.out.c_str(), sum.seconds);
  }
  catch (const std::exception& e) {
    std::cerr << "hocp_make_dataset: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
