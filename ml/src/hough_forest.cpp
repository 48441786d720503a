#include <hocp/ml/hough_forest.h>
#include <hocp/ml/split_quality.h>

#include <hocp/render/camera.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <numeric>
#include <random>
#include <thread>

namespace hocp::ml {

namespace {

// Grows one tree. Templates are first collected in a tree-local store and merged into the
// forest's store afterwards, so trees can grow in parallel without sharing state.
class TreeBuilder {
public:
  TreeBuilder(const TrainingSet& data, const ForestOptions& o, std::uint64_t seed, int tree_index,
              const TrainingProgress& progress)
    : data_(data), o_(o), rng_(seed), tree_index_(tree_index), progress_(progress),
      templates_(data.patches.dims(), data.patches.grid())
  {}

  void build(Tree& tree, std::vector<int> samples)
  {
    tree.nodes.clear();
    tree.leaves.clear();
    tree.depth = 0;
    tree.nodes.emplace_back();
    // Explicit stack: a depth-25 recursion is fine, but this keeps memory flat.
    struct Job {
      int node, depth;
      std::vector<int> samples;
    };
    std::vector<Job> stack;
    stack.push_back({0, 0, std::move(samples)});
    while (!stack.empty()) {
      Job job = std::move(stack.back());
      stack.pop_back();
      tree.depth = std::max(tree.depth, job.depth);
      float threshold = 0;
      int tmpl = -1;
      std::vector<int> left, right;
      if (int(job.samples.size()) > o_.min_leaf && job.depth < o_.max_depth &&
          findSplit(job.samples, tmpl, threshold)) {
        for (int s : job.samples)
          (data_.patches.distance(s, templates_, tmpl, o_.depth_eps_cells) <= threshold ? left : right)
              .push_back(s);
      }
      if (left.empty() || right.empty()) {
        makeLeaf(tree, job.node, job.samples);
      }
      else {
        TreeNode& n = tree.nodes[job.node];
        n.template_id = tmpl;
        n.threshold = threshold;
        n.left = int(tree.nodes.size());
        n.right = n.left + 1;
        tree.nodes.emplace_back();
        tree.nodes.emplace_back();
        const int l = tree.nodes[job.node].left, r = tree.nodes[job.node].right;
        stack.push_back({r, job.depth + 1, std::move(right)});
        stack.push_back({l, job.depth + 1, std::move(left)});
      }
      if (progress_ && tree.nodes.size() % 512 < 2)
        progress_(tree_index_, tree.nodes.size(), tree.depth);
    }
    if (progress_)
      progress_(tree_index_, tree.nodes.size(), tree.depth);
  }

  PatchStore& templates() { return templates_; }

private:
  bool findSplit(const std::vector<int>& samples, int& best_template, float& best_threshold)
  {
    // Score candidates on a bounded random subset of the node's samples.
    std::vector<int> eval = samples;
    if (int(eval.size()) > o_.max_split_samples) {
      std::shuffle(eval.begin(), eval.end(), rng_);
      eval.resize(o_.max_split_samples);
    }
    std::vector<Eigen::Vector3d> off(eval.size()), rot(eval.size());
    const Eigen::Quaternionf mean = meanRotation(data_.rotations, eval);
    for (std::size_t k = 0; k < eval.size(); ++k) {
      off[k] = data_.offsets[eval[k]].cast<double>();
      rot[k] = rotationLog(mean, data_.rotations[eval[k]]);
    }
    // Children must not be tiny: the Gaussian entropy of a handful of votes is dominated
    // by the regulariser and would reward splitting off single samples.
    const int min_child = std::max(
        3, int(std::lround(o_.min_leaf / 3.0 * double(eval.size()) / double(samples.size()))));
    std::uniform_int_distribution<std::size_t> pick(0, samples.size() - 1);
    std::uniform_real_distribution<float> unit(0.f, 1.f);
    SplitScore best;
    int best_sample = -1;
    std::vector<float> resp(eval.size()), taus(o_.thresholds);
    for (int k = 0; k < o_.templates; ++k) {
      const int t = samples[pick(rng_)];
      // Score the candidate template as a sample of the training store itself.
      float lo = 1e30f, hi = -1e30f;
      for (std::size_t i = 0; i < eval.size(); ++i) {
        resp[i] = data_.patches.distance(eval[i], data_.patches, t, o_.depth_eps_cells);
        lo = std::min(lo, resp[i]);
        hi = std::max(hi, resp[i]);
      }
      if (!(hi > lo))
        continue;
      for (auto& tau : taus)
        tau = lo + (hi - lo) * unit(rng_);
      const SplitScore sc = bestThreshold(resp, off, rot, taus, min_child, o_.offset_reg, o_.rotation_reg);
      if (sc.gain > best.gain) {
        best = sc;
        best_sample = t;
      }
    }
    if (best_sample < 0 || best.gain <= -1e299)
      return false;
    best_template = templates_.addTemplateOf(data_.patches, best_sample);
    best_threshold = best.threshold;
    return true;
  }

  void makeLeaf(Tree& tree, int node, const std::vector<int>& samples)
  {
    Leaf leaf;
    leaf.votes.reserve(samples.size());
    for (int s : samples)
      leaf.votes.push_back({data_.offsets[s], data_.rotations[s]});
    leaf.weight = samples.empty() ? 0.f : 1.f / float(samples.size() * std::max(1, o_.trees));
    tree.nodes[node].leaf = int(tree.leaves.size());
    tree.leaves.push_back(std::move(leaf));
  }

  const TrainingSet& data_;
  const ForestOptions& o_;
  std::mt19937_64 rng_;
  int tree_index_;
  const TrainingProgress& progress_;
  PatchStore templates_;
};

} // namespace

void HoughForest::train(const TrainingSet& data, const ForestOptions& o,
                        const TrainingProgress& progress)
{
  const std::size_t n = data.patches.size();
  if (n == 0)
    throw Error("HoughForest::train: no training patches");
  if (data.offsets.size() != n || data.rotations.size() != n)
    throw Error("HoughForest::train: offsets/rotations do not match the patches");
  if (o.trees < 1 || o.max_depth < 1 || o.min_leaf < 1 || o.templates < 1 || o.thresholds < 1 ||
      !(o.subset_fraction > 0 && o.subset_fraction <= 1))
    throw Error("HoughForest::train: invalid forest options");

  trees_.assign(o.trees, Tree{});
  std::vector<PatchStore> local(o.trees);
  std::mutex progress_mutex;
  TrainingProgress safe_progress;
  if (progress)
    safe_progress = [&](int t, std::size_t nodes, int depth) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(t, nodes, depth);
    };
  std::atomic<int> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto worker = [&] {
    for (int t = next++; t < o.trees; t = next++) {
      try {
        // Each tree has its own seed and subset: results do not depend on scheduling.
        std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ull + std::uint64_t(t) + 1);
        std::vector<int> all(n);
        std::iota(all.begin(), all.end(), 0);
        std::shuffle(all.begin(), all.end(), rng);
        all.resize(std::max<std::size_t>(1, std::size_t(o.subset_fraction * n)));
        std::sort(all.begin(), all.end());
        TreeBuilder builder(data, o, rng(), t, safe_progress);
        builder.build(trees_[t], std::move(all));
        local[t] = std::move(builder.templates());
      }
      catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        failure = std::current_exception();
      }
    }
  };
  int threads = o.threads > 0 ? o.threads : int(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min(threads, o.trees);
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k)
    pool.emplace_back(worker);
  worker();
  for (auto& th : pool)
    th.join();
  if (failure)
    std::rethrow_exception(failure);

  // Merge the tree-local template stores, renumbering template ids.
  templates_ = PatchStore(data.patches.dims(), data.patches.grid());
  for (int t = 0; t < o.trees; ++t) {
    const int base = int(templates_.size());
    for (std::size_t k = 0; k < local[t].size(); ++k)
      templates_.addTemplateOf(local[t], int(k));
    for (auto& node : trees_[t].nodes)
      if (node.template_id >= 0)
        node.template_id += base;
  }
  eps_ = o.depth_eps_cells;
}

void HoughForest::leaves(const PatchStore& query, int id, std::vector<const Leaf*>& out) const
{
  out.clear();
  // distance() indexes both histograms with the query's d and both cell grids with its G:
  // a store of another size would read out of bounds, so it is refused here.
  if (query.dims() != templates_.dims() || query.grid() != templates_.grid())
    throw Error("HoughForest::leaves: the query patches have d = " + std::to_string(query.dims()) +
                ", grid " + std::to_string(query.grid()) + " but the forest was trained for d = " +
                std::to_string(templates_.dims()) + ", grid " + std::to_string(templates_.grid()));
  if (id < 0 || std::size_t(id) >= query.size())
    throw Error("HoughForest::leaves: patch " + std::to_string(id) + " is not in the query store (" +
                std::to_string(query.size()) + " patches)");
  for (const Tree& tree : trees_) {
    int node = 0;
    while (tree.nodes[node].leaf < 0) {
      const TreeNode& n = tree.nodes[node];
      node = query.distance(id, templates_, n.template_id, eps_) <= n.threshold ? n.left : n.right;
    }
    out.push_back(&tree.leaves[tree.nodes[node].leaf]);
  }
}

} // namespace hocp::ml
