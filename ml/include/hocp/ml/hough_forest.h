#pragma once
// The Hough forest of method.md section 5: template splits with a depth check; leaves vote
// for the object centre offset and rotation. Trained on object patches only (the paper),
// or also on background patches (issue 15): nodes then choose between the class entropy
// and the vote information gain, as in Gall and Lempitsky's Hough forests, and leaves keep
// the foreground probability beside the votes of their object patches.
#include <hocp/ml/patch_store.h>

#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

/** \brief The Hough forest: compact patches, split search, training, mean shift and
 *  forest files. */
namespace hocp::ml {

/** \brief Forest training parameters (method.md section 5, doc/registration.md). */
struct ForestOptions {
  int trees = 3;                 ///< trees, each on its own random subset
  int max_depth = 25;            ///< a node at this depth becomes a leaf
  int min_leaf = 15;             ///< a node with <= min_leaf samples becomes a leaf
  double subset_fraction = 0.6;  ///< random subset of the patches per tree
  int templates = 20;            ///< candidate templates per node
  int thresholds = 15;           ///< thresholds per template, uniform in the observed range
  int max_split_samples = 1500;  ///< candidates are scored on at most this many samples
  float depth_eps_cells = 2.f;   ///< depth-check tolerance (lattice cells)
  double offset_reg = 1e-6;      ///< (0.01 Phi)^2, metres^2: set from the diameter
  double rotation_reg = 3.05e-4; ///< (1 degree)^2 in rad^2
  std::uint64_t seed = 1;        ///< tree i uses a seed derived from this and i
  int threads = 0;               ///< 0 = all cores; the forest is the same for any count
  /// With background patches: the chance that a node holding both classes is split by the
  /// class entropy rather than by the votes' information gain (Gall and Lempitsky draw
  /// one or the other per node: 0.5). A node whose scored samples (max_split_samples of
  /// them at most) hold under 5% of either class is always split by the class entropy
  /// (nearly all background) or by the votes (nearly all object).
  double class_split_probability = 0.5;
};

/** \brief Labelled training patches: patches[i] has offset[i] (object centre minus the
 *  patch centre point, camera frame, metres) and rotation[i] (model to camera). With
 *  `foreground` given, patches whose flag is 0 are background (clutter): their offset and
 *  rotation are not read. */
struct TrainingSet {
  PatchStore patches;                        ///< the samples
  std::vector<Eigen::Vector3f> offsets;      ///< one per patch (metres)
  std::vector<Eigen::Quaternionf> rotations; ///< one per patch
  std::vector<std::uint8_t> foreground;      ///< one per patch (1 = object); empty: all object

  /** \brief Patch i shows the object. */
  bool isForeground(std::size_t i) const { return foreground.empty() || foreground[i] != 0; }
};

/** \brief What one training patch stored in a leaf says about the object. */
struct Vote {
  Eigen::Vector3f offset = Eigen::Vector3f::Zero();             ///< object centre minus patch centre (metres)
  Eigen::Quaternionf rotation = Eigen::Quaternionf::Identity(); ///< model to camera
};

/** \brief A split or a leaf of a tree. */
struct TreeNode {
  ///@{
  std::int32_t left = -1, right = -1; ///< children; -1 for a leaf
  ///@}
  std::int32_t template_id = -1; ///< into the forest's template store
  float threshold = 0;           ///< go left iff F(S, T) <= threshold
  std::int32_t leaf = -1;        ///< into the tree's leaves, for a leaf node
};

/** \brief The votes of the object patches that reached a leaf. */
struct Leaf {
  std::vector<Vote> votes; ///< one per object (foreground) training patch
  float weight = 0;        ///< per vote: 1 / (votes * trees)
  /// Probability that a patch reaching this leaf shows the object, with the classes
  /// weighted to equal totals (1 for a forest trained without background patches).
  float foreground = 1;
};

/** \brief One tree of the forest. */
struct Tree {
  std::vector<TreeNode> nodes; ///< nodes[0] is the root
  std::vector<Leaf> leaves;    ///< indexed by TreeNode::leaf
  int depth = 0;               ///< deepest leaf
};

/** \brief Progress of one tree's training: the tree is done when `settled` equals
 *  `samples` (a measure of the work left, for an ETA). */
struct TreeProgress {
  int tree = 0;            ///< which tree
  std::size_t nodes = 0;   ///< nodes so far
  int depth = 0;           ///< the deepest so far
  std::size_t settled = 0; ///< training samples that have reached a leaf
  std::size_t samples = 0; ///< the tree's training samples (its subset)
};
/** \brief Called during HoughForest::train(), from one thread at a time. */
using TrainingProgress = std::function<void(const TreeProgress&)>;

/** \brief Trees whose splits are template tests F(S, T) <= threshold on compact patches
 *  (PatchStore::distance()) and whose leaves hold votes. Saved and loaded by forest_io.h. */
class HoughForest {
public:
  HoughForest() = default;

  /** \brief Trains options.trees trees in parallel. Deterministic for options.seed,
   *  whatever options.threads is. \throws hocp::Error on an empty or inconsistent set. */
  void train(const TrainingSet& data, const ForestOptions& options, const TrainingProgress& progress = {});

  /** \brief The leaf reached in each tree by patch `id` of `query`.
   *  \throws hocp::Error if `query` has another d or grid than the templates, or no patch `id`. */
  void leaves(const PatchStore& query, int id, std::vector<const Leaf*>& out) const;

  /** \brief Mean over the trees of the foreground probability of the leaves `leaves()`
   *  returned for one patch (1 for a forest trained without background patches). */
  static float foregroundProbability(const std::vector<const Leaf*>& leaves);
  /** \brief Some leaf's foreground probability is below 1: trained with background patches. */
  bool knowsBackground() const;

  /** \brief The trained trees. */
  const std::vector<Tree>& trees() const { return trees_; }
  /** \brief The split templates the nodes' template_id index. */
  const PatchStore& templates() const { return templates_; }
  /** \brief Depth-check tolerance of the split tests (lattice cells). */
  float depthEps() const { return eps_; }
  /** \brief No tree: not trained or loaded. */
  bool empty() const { return trees_.empty(); }

  // Persistence is in forest_io.h; these give it access.
  /** \brief Write access for the loader (forest_io.h). */
  std::vector<Tree>& mutableTrees() { return trees_; }
  /** \brief Write access for the loader (forest_io.h). Forgets the templates' grown masks
   *  until setDepthEps() grows them again, so none is used stale. */
  PatchStore& mutableTemplates()
  {
    grown_.clear();
    return templates_;
  }
  /** \brief Set by the loader (forest_io.h), after the templates: grows their masks. */
  void setDepthEps(float eps);

private:
  /** Grows every template's cell masks by eps once (PatchStore::grownSlabs). */
  void growTemplates();

  std::vector<Tree> trees_;
  PatchStore templates_;
  float eps_ = 2.f;
  std::vector<std::uint32_t> grown_; // grid^2 grown masks per template, for leaves()
};

} // namespace hocp::ml
