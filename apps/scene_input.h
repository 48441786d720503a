#pragma once
// The scene every tool that registers takes, one way: `--scene S.pcd` (an organized cloud)
// or `--depth D.png --camera CAM` (a 16-bit depth PNG), with the same flags, checks and
// messages in each.
#include "cli.h"

#include <hocp/core/camera.h>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace hocp::apps {

struct SceneInput {
  DepthImage depth; ///< metres, 0 = no depth
  Intrinsics K;
  /// The cloud's points for --scene (K.width x K.height, NaN where there is no depth), as
  /// the sensor gave them; empty for a depth PNG.
  std::vector<Eigen::Vector3f> points;
  bool fromCloud() const { return !points.empty(); }
};

/** \brief Declares --scene, --scene-units, --depth, --depth-scale and --camera. */
void declareSceneFlags(cli::CommandLine& cl);

/** \brief The scene of --scene or --depth (exactly one). A cloud's camera is --camera (its
 *  pixel convention, PCL's 0 or BOP's 0.5, is the one its points fit; intrinsics that fit
 *  neither are refused with the ones that would) or, without it, fitted to the points.
 *  \throws hocp::Error, std::invalid_argument naming the file and what is wrong: no file,
 *  not organized, no valid depth, depth in the wrong unit, a bad camera. */
SceneInput readSceneArgs(const cli::CommandLine& args);

/** \brief `path` exists and is a file. \throws hocp::Error "what 'path' does not exist". */
void requireFile(const std::string& what, const std::string& path);

/** \brief The files a run would write, checked before any work: none may exist unless
 *  `overwrite` (--overwrite), and each one's folder must. Empty paths are skipped.
 *  \throws std::invalid_argument "'path' exists (use --overwrite to replace it)" or
 *  "'path': no folder 'dir'". */
void checkOutputFiles(const std::vector<std::string>& paths, bool overwrite);

} // namespace hocp::apps
