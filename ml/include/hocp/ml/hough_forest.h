#pragma once
// The Hough forest of method.md section 5: template splits with a depth check, trained
// on positive patches only; leaves vote for the object centre offset and rotation.
#include <hocp/ml/patch_store.h>

#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace hocp::ml {

struct ForestOptions {
  int trees = 3;
  int max_depth = 25;
  int min_leaf = 15;              ///< a node with <= min_leaf samples becomes a leaf
  double subset_fraction = 0.6;   ///< random subset of the patches per tree
  int templates = 20;             ///< candidate templates per node
  int thresholds = 15;            ///< thresholds per template, uniform in the observed range
  int max_split_samples = 1500;   ///< candidates are scored on at most this many samples
  float depth_eps_cells = 2.f;    ///< depth-check tolerance (lattice cells)
  double offset_reg = 1e-6;       ///< (0.01 Phi)^2, metres^2: set from the diameter
  double rotation_reg = 3.05e-4;  ///< (1 degree)^2 in rad^2
  std::uint64_t seed = 1;
  int threads = 0;                ///< 0 = all cores; the forest is the same for any count
};

/** \brief Labelled training patches: patches[i] has offset[i] (object centre minus the
 *  patch centre point, camera frame, metres) and rotation[i] (model to camera). */
struct TrainingSet {
  PatchStore patches;
  std::vector<Eigen::Vector3f> offsets;
  std::vector<Eigen::Quaternionf> rotations;
};

struct Vote {
  Eigen::Vector3f offset = Eigen::Vector3f::Zero();
  Eigen::Quaternionf rotation = Eigen::Quaternionf::Identity();
};

struct TreeNode {
  std::int32_t left = -1, right = -1; ///< children; -1 for a leaf
  std::int32_t template_id = -1;      ///< into the forest's template store
  float threshold = 0;                ///< go left iff F(S, T) <= threshold
  std::int32_t leaf = -1;             ///< into the tree's leaves, for a leaf node
};

struct Leaf {
  std::vector<Vote> votes;
  float weight = 0; ///< per vote: 1 / (leaf size * trees)
};

struct Tree {
  std::vector<TreeNode> nodes; ///< nodes[0] is the root
  std::vector<Leaf> leaves;
  int depth = 0;
};

/** \brief Progress of training: tree index, nodes so far, current depth. */
using TrainingProgress = std::function<void(int tree, std::size_t nodes, int depth)>;

class HoughForest {
public:
  HoughForest() = default;

  /** \brief Trains options.trees trees in parallel. Deterministic for options.seed,
   *  whatever options.threads is. \throws hocp::Error on an empty or inconsistent set. */
  void train(const TrainingSet& data, const ForestOptions& options,
             const TrainingProgress& progress = {});

  /** \brief The leaf reached in each tree by patch `id` of `query` (same d and grid). */
  void leaves(const PatchStore& query, int id, std::vector<const Leaf*>& out) const;

  const std::vector<Tree>& trees() const { return trees_; }
  const PatchStore& templates() const { return templates_; }
  float depthEps() const { return eps_; }
  bool empty() const { return trees_.empty(); }

  // Persistence is in forest_io.h; these give it access.
  std::vector<Tree>& mutableTrees() { return trees_; }
  PatchStore& mutableTemplates() { return templates_; }
  void setDepthEps(float eps) { eps_ = eps; }

private:
  std::vector<Tree> trees_;
  PatchStore templates_;
  float eps_ = 2.f;
};

} // namespace hocp::ml
