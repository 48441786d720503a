// hocp_demo: the README's first command. Needs no downloaded data: it generates an object
// and a cluttered table scene, then registers the object with every method and prints
// the pose error and the time of each.
#include "cli.h"
#include <hocp/eval/ihf_methods.h>
#include <hocp/registration/ihf_training.h>

#include <hocp/eval/method.h>
#include <hocp/core/stopwatch.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/targets.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

namespace {

} // namespace

int main(int argc, char** argv)
{
  using namespace hocp;
  ClutteredSceneOptions so;
  so.seed = 2; // 57% visible: the forest succeeds here; seeds 1, 3, 4 (42-50%) defeat every method
  // OpenCV's PPF at its own step (0.05) trains for minutes: the demo's row takes the
  // cheaper 0.08 and says so in its name (hocp_bench runs the default).
  std::vector<std::string> methods = {"ihf-k0",      "ihf", "ihf+icp", "icp", "pcl-ppf+icp", "cv-ppf+icp:step=0.08",
                                      "fpfh-sac+icp"};
  bool train_forest = true;
  auto forests = std::make_shared<eval::ForestSource>();
  eval::registerIhfMethods(forests);
  const int parsed = cli::run("hocp_demo", [&] {
    std::string names;
    for (const auto& n : eval::methodNames())
      names += (names.empty() ? "" : ", ") + n;
    cli::CommandLine args("hocp_demo",
                          "usage: hocp_demo [options]\n"
                          "Generates an object and a cluttered scene, trains a small iterative Hough forest on the "
                          "object, registers it with each method and prints pose error (ADD) and time. Needs no "
                          "downloaded data.");
    args.integer("seed", "N", "the scene's seed (default 2: 57% of the object visible)")
        .integer("distractors", "N", "distractor solids on the table (default 5; the occluder comes on top)")
        .text("methods", "a,b,...",
              "the methods (default ihf-k0, ihf, ihf+icp, icp, pcl-ppf+icp, "
              "cv-ppf+icp:step=0.08, fpfh-sac+icp)")
        .flag("no-forest", "no forest: only the methods that need none")
        .epilogue("methods: " + names + ", ihf-k0, ihf, ihf+icp, ihf+refine");
    if (!args.parse(argc, argv))
      return 0;
    const long long seed = args.integer("seed", (long long)(so.seed));
    const long long distractors = args.integer("distractors", so.distractors);
    if (seed < 0 || distractors < 0 || distractors > 100)
      throw cli::UsageError("--seed must be >= 0 and --distractors in 0..100");
    so.seed = std::uint64_t(seed);
    so.distractors = int(distractors);
    if (args.has("methods"))
      methods = cli::splitList(args.str("methods"));
    train_forest = !args.has("no-forest");
    return -1; // go on
  });
  if (parsed != -1)
    return parsed;

  try {
    const auto t0 = StageClock::now();
    const Mesh object = makeDemoObject();
    const auto scene = makeClutteredScene(object, so);
    const double diameter = object.diameter();
    const eval::ObjectModel model = eval::makeObjectModel(1, object, diameter);
    // The coarse 2D box a detector would give: enlarged and shifted as in the benchmark.
    const Box box = eval::coarseBox(scene->object_box, so.seed, 0, 0, 0).clipped(scene->K.width, scene->K.height);
    const auto crop = depthToCloud(scene->depth, scene->K, box);
    std::printf("HoCP demo: generated object '%s' (diameter %.0f mm, %zu triangles)\n", object.name.c_str(),
                diameter * 1e3, object.triangles.size());
    std::printf("scene seed %llu: table + %d distractors, object %.0f%% visible at %.2f m,\n"
                "coarse box %d,%d %dx%d with %zu depth points (object and clutter)\n\n",
                (unsigned long long)so.seed, so.distractors + (so.occluder ? 1 : 0), 100 * scene->visible_fraction,
                scene->object_pose.translation().norm(), box.x, box.y, box.width, box.height, crop->size());

    if (train_forest) {
      // A small forest: the demo's object, views at the scene's distance (the paper trains
      // at one distance too). Full-size training is hocp_train's job.
      const IhfTrainingOptions to = IhfTrainingOptions::quick(so.camera_distance);
      IhfTrainingStats stats;
      const auto t_train = StageClock::now();
      std::size_t last_views_pct = 101, last_trees_pct = 101;
      auto forest = trainIhf(
          object, to,
          [&](const std::string& stage, std::size_t done, std::size_t total, const std::string& detail) {
            // A line per 25% of the views and of the trees' training samples.
            const std::size_t pct = 100 * done / std::max<std::size_t>(1, total);
            std::size_t& last = stage == "views" ? last_views_pct : last_trees_pct;
            if (pct / 25 == last / 25 && done != total)
              return;
            last = pct;
            std::printf("training: %s %zu%% (%s)\n", stage.c_str(), pct, detail.c_str());
            std::fflush(stdout);
          },
          &stats);
      std::printf("trained a %d-tree forest on %zu views, %zu patches in %.1f s\n\n", to.forest.trees, stats.views,
                  stats.patches, secondsSince(t_train));
      forests->add(model.obj_id, forest);
    }
    else
      methods.erase(
          std::remove_if(methods.begin(), methods.end(), [](const std::string& m) { return m.rfind("ihf", 0) == 0; }),
          methods.end());

    std::vector<Eigen::Vector3f> eval_points;
    for (const auto& p : model.cloud->points)
      eval_points.emplace_back(p.x, p.y, p.z);
    std::printf("%-22s %10s %9s %8s %10s %10s\n", "method", "ADD [mm]", "ADD/diam", "correct", "train [s]",
                "time [ms]");
    for (const auto& name : methods) {
      auto method = eval::createMethod(name);
      const double train_s = method->prepare(model); // the forest was trained above
      eval::MethodInput in;
      in.depth = &scene->depth;
      in.K = scene->K;
      in.box = box;
      in.box_margin = eval::TargetOptions{}.enlarge; // (the box is made as the benchmark's)
      in.crop = crop;
      in.model = &model;
      const eval::MethodResult r = method->estimate(in);
      if (!r.ok) {
        std::printf("%-22s %10s %9s %8s %10.2f %10.1f  (%s)\n", name.c_str(), "-", "-", "no", train_s, r.seconds * 1e3,
                    r.error.c_str());
        continue;
      }
      const double err = eval::addError(eval_points, scene->object_pose, r.pose);
      std::printf("%-22s %10.1f %9.3f %8s %10.2f %10.1f\n", name.c_str(), err * 1e3, err / diameter,
                  eval::isCorrect(err, diameter, 0.10) ? "yes" : "no", train_s, r.seconds * 1e3);
    }
    std::printf("\ncorrect = ADD <= 0.10 x diameter. Total %.1f s.\n", secondsSince(t0));
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "hocp_demo: %s\n", e.what());
    return 1;
  }
  return 0;
}
