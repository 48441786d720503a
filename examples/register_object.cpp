// Tutorial part 2 (doc/tutorial.md): register a trained object in a depth image with
// hocp::IhfEstimator, given a coarse 2D box, and read the pose, score and iterations.
//
//   register_object --forest object.ihf [--depth depth.png --camera fx,fy,cx,cy --box x,y,w,h]
//
// Without --depth it generates a cluttered table scene holding the demo object (the one
// train_forest trains on by default) and checks the pose against the scene's ground
// truth: the exit status is 1 if the pose is wrong.
#include <hocp/eval/bop.h>      // readDepthPng
#include <hocp/eval/metrics.h>  // addError, isCorrect
#include <hocp/eval/targets.h>  // coarseBox
#include <hocp/registration/ihf_estimator.h>
#include <hocp/render/synthetic.h>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

// "a,b,c" -> numbers; throws naming the option if there are not `count` of them.
std::vector<double> numbers(const std::string& option, const std::string& text, std::size_t count)
{
  std::vector<double> v;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    }
    catch (const std::exception&) {
    }
    if (used == 0 || used != item.size())
      throw std::invalid_argument(option + ": '" + item + "' is not a number");
    v.push_back(x);
  }
  if (v.size() != count)
    throw std::invalid_argument(option + " needs " + std::to_string(count) + " comma-separated numbers");
  return v;
}

} // namespace

int main(int argc, char** argv)
{
  std::string forest_path, depth_path, camera, box_text;
  bool bad = argc % 2 == 0; // options come in pairs
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string arg = argv[i];
    if (arg == "--forest")
      forest_path = argv[i + 1];
    else if (arg == "--depth")
      depth_path = argv[i + 1];
    else if (arg == "--camera")
      camera = argv[i + 1];
    else if (arg == "--box")
      box_text = argv[i + 1];
    else
      bad = true;
  }
  if (bad || forest_path.empty() || (depth_path.empty() != camera.empty()) ||
      (depth_path.empty() != box_text.empty())) {
    std::fprintf(stderr, "usage: register_object --forest object.ihf"
                         " [--depth depth.png --camera fx,fy,cx,cy --box x,y,w,h]\n");
    return 2;
  }

  try {
    // The forest, its training configuration and its object, from one file.
    const std::shared_ptr<hocp::IhfModel> model = hocp::IhfModel::load(forest_path);
    std::printf("forest for '%s' (diameter %.1f mm)\n", model->info.name.c_str(), 1e3 * model->info.diameter);

    hocp::DepthImage depth; // metres, 0 = no measurement
    hocp::Intrinsics K;
    hocp::Box box;
    std::unique_ptr<hocp::ClutteredScene> scene;
    if (depth_path.empty()) {
      const hocp::Mesh object = hocp::makeDemoObject();
      if (model->info.name != object.name)
        throw std::invalid_argument("the generated scene holds '" + object.name + "', not '" +
                                    model->info.name + "': pass --depth, --camera and --box");
      hocp::ClutteredSceneOptions scene_options;
      scene_options.seed = 2; // a table, 6 distractors, the object 57% visible
      scene = hocp::makeClutteredScene(object, scene_options);
      depth = scene->depth;
      K = scene->K;
      // A detector's box: the object's box enlarged by 10% and shifted by up to 5%.
      box = hocp::eval::coarseBox(scene->object_box, scene_options.seed, 0, 0, 0).clipped(K.width, K.height);
    }
    else {
      const std::vector<double> c = numbers("--camera", camera, 4);
      const std::vector<double> b = numbers("--box", box_text, 4);
      for (double v : b)
        if (!(std::abs(v) < 1e6))
          throw std::invalid_argument("--box: " + box_text + " is not a box in pixels");
      box = {int(b[0]), int(b[1]), int(b[2]), int(b[3])};
      depth = hocp::bop::readDepthPng(depth_path); // 16-bit PNG in millimetres -> metres
      K.fx = c[0];
      K.fy = c[1];
      K.cx = c[2];
      K.cy = c[3];
      K.width = depth.width;
      K.height = depth.height;
      K.validate();
    }
    std::printf("box %d,%d %dx%d in a %dx%d depth image\n", box.x, box.y, box.width, box.height, depth.width,
                depth.height);

    // k = 5 refinement iterations after the initial registration, psi = 0.97 / 1.03.
    hocp::IhfOptions options;
    const hocp::IhfEstimator estimator(model, options);
    const hocp::IhfResult result = estimator.estimate(depth, K, box); // never throws
    if (!result.ok) {
      std::fprintf(stderr, "register_object: no pose: %s\n", result.error.c_str());
      return 1;
    }

    std::printf("\niteration  pixels  patches   score  time [ms]\n");
    for (std::size_t k = 0; k < result.iterations.size(); ++k) {
      const hocp::IhfIteration& it = result.iterations[k];
      std::printf("%9zu %7zu %8zu %7.3f %10.1f\n", k, it.pixels, it.patches, it.score, 1e3 * it.seconds);
    }
    const Eigen::Matrix3d R = result.pose.linear();
    const Eigen::Vector3d t = result.pose.translation();
    std::printf("\npose (model to camera), score %.3f, %.0f ms:\n", result.score, 1e3 * result.seconds);
    for (int r = 0; r < 3; ++r)
      std::printf("  %9.5f %9.5f %9.5f   %8.4f\n", R(r, 0), R(r, 1), R(r, 2), t(r));
    std::printf("top hypotheses, best first:");
    for (const hocp::IhfHypothesis& h : result.top)
      std::printf(" %.3f", h.score);
    std::printf("\n");

    if (scene) {
      // ADD: mean distance between the model's vertices under the two poses.
      const double add = hocp::eval::addError(model->points(), scene->object_pose, result.pose);
      const bool correct = hocp::eval::isCorrect(add, model->info.diameter, 0.10);
      std::printf("\nground truth: ADD %.1f mm = %.3f diameters: %s\n", 1e3 * add, add / model->info.diameter,
                  correct ? "correct (<= 0.10)" : "WRONG (> 0.10)");
      return correct ? 0 : 1;
    }
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "register_object: %s\n", e.what());
    return 1;
  }
  return 0;
}
