// Tutorial part 1 (doc/tutorial.md): train an iterative Hough forest for one object and
// save it as a .ihf file.
//
//   train_forest [--mesh object.ply [--units mm|m]] [--out object.ihf] [--full] [--overwrite]
//
// Without --mesh it trains on the generated demo object (hocp::makeDemoObject()), which
// the other two examples find in their generated scene.
#include <hocp/registration/ihf_training.h>
#include <hocp/render/synthetic.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>

int main(int argc, char** argv)
{
  std::string mesh_path, out_path = "demo_object.ihf";
  hocp::LengthUnit units = hocp::LengthUnit::Auto;
  bool full = false, overwrite = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--mesh" && has_value)
      mesh_path = argv[++i];
    else if (arg == "--out" && has_value)
      out_path = argv[++i];
    else if (arg == "--units" && has_value) {
      const std::string u = argv[++i];
      if (u != "mm" && u != "m") {
        std::fprintf(stderr, "train_forest: --units must be mm or m, not '%s'\n", u.c_str());
        return 2;
      }
      units = u == "mm" ? hocp::LengthUnit::Millimetres : hocp::LengthUnit::Metres;
    }
    else if (arg == "--full")
      full = true;
    else if (arg == "--overwrite")
      overwrite = true;
    else {
      std::fprintf(stderr, "usage: train_forest [--mesh object.ply [--units mm|m]] [--out object.ihf]"
                           " [--full] [--overwrite]\n");
      return 2;
    }
  }
  if (!overwrite && std::filesystem::exists(out_path)) {
    std::fprintf(stderr, "train_forest: '%s' exists; pass --overwrite to replace it\n", out_path.c_str());
    return 2;
  }

  try {
    // The object: any mesh PCL reads (PLY, OBJ, STL, VTK), converted to metres.
    const hocp::Mesh mesh = mesh_path.empty() ? hocp::makeDemoObject() : hocp::loadMesh(mesh_path, units);
    std::printf("object '%s': %zu triangles, diameter %.1f mm\n", mesh.name.c_str(), mesh.triangles.size(),
                1e3 * mesh.diameter());

    // The defaults (679 views, N = 100, d = 256, g = 1/3) take minutes and GBs; the
    // quick one trains in about a minute, with views rendered from 0.8 m.
    const hocp::IhfTrainingOptions options =
        full ? hocp::IhfTrainingOptions{} : hocp::IhfTrainingOptions::quick(0.8);

    // Progress: one line per quarter of the views, and of the trees' training samples
    // that have reached a leaf.
    std::size_t last_quarter = 0, last_tree_quarter = 0;
    auto progress = [&](const std::string& stage, std::size_t done, std::size_t total,
                        const std::string& detail) {
      if (stage == "views") {
        const std::size_t quarter = 4 * done / std::max<std::size_t>(total, 1);
        if (quarter > last_quarter) {
          last_quarter = quarter;
          std::printf("  views %zu/%zu (%s)\n", done, total, detail.c_str());
        }
      }
      else if (stage == "trees") {
        const std::size_t quarter = 4 * done / std::max<std::size_t>(total, 1);
        if (quarter > last_tree_quarter) {
          last_tree_quarter = quarter;
          std::printf("  trees %zu%% (%s)\n", 25 * quarter, detail.c_str());
        }
      }
      std::fflush(stdout);
    };

    hocp::IhfTrainingStats stats;
    const std::shared_ptr<hocp::IhfModel> model = hocp::trainIhf(mesh, options, progress, &stats);
    std::printf("trained %d trees on %zu views and %zu patches (%.1f s views, %.1f s trees)\n",
                options.forest.trees, stats.views, stats.patches, stats.seconds_views, stats.seconds_trees);

    // Written under a temporary name and renamed: an interrupted run leaves no half file.
    model->save(out_path);
    std::printf("saved %s (%.1f MB)\n", out_path.c_str(),
                double(std::filesystem::file_size(out_path)) / 1e6);
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "train_forest: %s\n", e.what());
    return 1;
  }
  return 0;
}
