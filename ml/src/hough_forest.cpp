#include <hocp/ml/hough_forest.h>
#include <hocp/ml/split_quality.h>

#include <hocp/core/camera.h>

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
  {
    for (std::size_t i = 0; i < data.patches.size(); ++i)
      (data.isForeground(i) ? total_foreground_ : total_background_) += 1;
  }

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
    const std::size_t total = samples.size();
    std::size_t settled = 0; // samples that reached a leaf: the share of the tree done
    stack.push_back({0, 0, std::move(samples)});
    while (!stack.empty()) {
      Job job = std::move(stack.back());
      stack.pop_back();
      tree.depth = std::max(tree.depth, job.depth);
      float threshold = 0;
      int tmpl = -1;
      std::vector<int> left, right;
      if (int(job.samples.size()) > o_.min_leaf && job.depth < o_.max_depth && countForeground(job.samples) > 0 &&
          findSplit(job.samples, tmpl, threshold)) {
        std::vector<std::uint32_t> grown(std::size_t(templates_.grid()) * templates_.grid());
        templates_.grownSlabs(tmpl, o_.depth_eps_cells, grown.data());
        const std::uint16_t* ht = templates_.histogram(tmpl);
        for (int s : job.samples)
          (data_.patches.distanceAtMost(s, ht, grown.data(), threshold) ? left : right).push_back(s);
      }
      if (left.empty() || right.empty()) {
        makeLeaf(tree, job.node, job.samples);
        settled += job.samples.size();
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
        progress_({tree_index_, tree.nodes.size(), tree.depth, settled, total});
    }
    if (progress_)
      progress_({tree_index_, tree.nodes.size(), tree.depth, settled, total});
  }

  PatchStore& templates() { return templates_; }

private:
  std::size_t countForeground(const std::vector<int>& samples) const
  {
    if (data_.foreground.empty())
      return samples.size();
    std::size_t n = 0;
    for (int s : samples)
      n += data_.foreground[s] != 0;
    return n;
  }

  // Which measure splits a node: the class entropy where background is a real share of
  // it, the votes' information gain where the object is; mixed nodes draw one
  // (ForestOptions::class_split_probability).
  bool splitByClass(std::size_t foreground, std::size_t n)
  {
    const double share = double(foreground) / double(n);
    if (share >= 0.95)
      return false;
    if (share < 0.05)
      return true;
    return std::uniform_real_distribution<double>(0, 1)(rng_) < o_.class_split_probability;
  }

  bool findSplit(const std::vector<int>& samples, int& best_template, float& best_threshold)
  {
    // Score candidates on a bounded random subset of the node's samples.
    std::vector<int> eval = samples;
    if (int(eval.size()) > o_.max_split_samples) {
      std::shuffle(eval.begin(), eval.end(), rng_);
      eval.resize(o_.max_split_samples);
    }
    std::vector<std::uint8_t> is_fg(eval.size());
    std::vector<int> fg; // positions in eval of the object samples
    for (std::size_t k = 0; k < eval.size(); ++k)
      if ((is_fg[k] = data_.isForeground(std::size_t(eval[k]))))
        fg.push_back(int(k));
    if (fg.empty())
      return false;
    const bool by_class = fg.size() < eval.size() && splitByClass(fg.size(), eval.size());
    std::vector<Eigen::Vector3d> off, rot;
    if (!by_class) {
      // The votes' gain is measured on the object samples alone: background has no vote.
      std::vector<int> fg_ids(fg.size());
      for (std::size_t j = 0; j < fg.size(); ++j)
        fg_ids[j] = eval[fg[j]];
      const Eigen::Quaternionf mean = meanRotation(data_.rotations, fg_ids);
      off.resize(fg.size());
      rot.resize(fg.size());
      for (std::size_t j = 0; j < fg.size(); ++j) {
        off[j] = data_.offsets[fg_ids[j]].cast<double>();
        rot[j] = rotationLog(mean, data_.rotations[fg_ids[j]]);
      }
    }
    // Children must not be tiny: the Gaussian entropy of a handful of votes is dominated
    // by the regulariser and would reward splitting off single samples.
    const std::size_t scored = by_class ? eval.size() : fg.size();
    const int min_child = std::max(3, int(std::lround(o_.min_leaf / 3.0 * double(scored) / double(samples.size()))));
    std::uniform_int_distribution<std::size_t> pick(0, samples.size() - 1);
    std::uniform_real_distribution<float> unit(0.f, 1.f);
    SplitScore best;
    int best_sample = -1;
    // The object samples' responses, for the votes' gain of a node that also holds background.
    const bool mixed_votes = !by_class && fg.size() < eval.size();
    std::vector<float> resp(eval.size()), fg_resp(mixed_votes ? fg.size() : 0), taus(o_.thresholds);
    std::vector<std::uint32_t> grown(std::size_t(data_.patches.grid()) * data_.patches.grid());
    for (int k = 0; k < o_.templates; ++k) {
      const int t = samples[pick(rng_)];
      // Score the candidate template as a sample of the training store itself.
      data_.patches.grownSlabs(t, o_.depth_eps_cells, grown.data());
      const std::uint16_t* ht = data_.patches.histogram(t);
      float lo = 1e30f, hi = -1e30f;
      for (std::size_t i = 0; i < eval.size(); ++i) {
        resp[i] = data_.patches.distance(eval[i], ht, grown.data());
        lo = std::min(lo, resp[i]);
        hi = std::max(hi, resp[i]);
      }
      if (!(hi > lo))
        continue;
      for (auto& tau : taus)
        tau = lo + (hi - lo) * unit(rng_);
      SplitScore sc;
      if (by_class) {
        sc = bestClassThreshold(resp, is_fg, taus, min_child);
      }
      else {
        for (std::size_t j = 0; j < fg_resp.size(); ++j)
          fg_resp[j] = resp[fg[j]];
        sc = bestThreshold(mixed_votes ? fg_resp : resp, off, rot, taus, min_child, o_.offset_reg, o_.rotation_reg);
      }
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
    std::size_t background = 0;
    for (int s : samples) {
      if (data_.isForeground(std::size_t(s)))
        leaf.votes.push_back({data_.offsets[s], data_.rotations[s]});
      else
        ++background;
    }
    leaf.weight = leaf.votes.empty() ? 0.f : 1.f / float(leaf.votes.size() * std::max(1, o_.trees));
    // The classes weighted to equal totals, so that the probability does not follow how
    // many background patches training happened to sample.
    if (total_background_ > 0 && total_foreground_ > 0) {
      const double f = double(leaf.votes.size()) / total_foreground_, b = double(background) / total_background_;
      leaf.foreground = f + b > 0 ? float(f / (f + b)) : 0.f;
    }
    tree.nodes[node].leaf = int(tree.leaves.size());
    tree.leaves.push_back(std::move(leaf));
  }

  const TrainingSet& data_;
  const ForestOptions& o_;
  std::mt19937_64 rng_;
  int tree_index_;
  const TrainingProgress& progress_;
  PatchStore templates_;
  double total_foreground_ = 0, total_background_ = 0; // over the whole training set
};

} // namespace

void HoughForest::train(const TrainingSet& data, const ForestOptions& o, const TrainingProgress& progress)
{
  const std::size_t n = data.patches.size();
  if (n == 0)
    throw Error("HoughForest::train: no training patches");
  if (data.offsets.size() != n || data.rotations.size() != n)
    throw Error("HoughForest::train: offsets/rotations do not match the patches");
  if (!data.foreground.empty() && data.foreground.size() != n)
    throw Error("HoughForest::train: the foreground flags do not match the patches");
  if (!data.foreground.empty() && std::find(data.foreground.begin(), data.foreground.end(), 1) == data.foreground.end())
    throw Error("HoughForest::train: every patch is background: nothing to vote with");
  if (!(o.class_split_probability >= 0 && o.class_split_probability <= 1))
    throw Error("HoughForest::train: class_split_probability must be in [0, 1]");
  if (o.trees < 1 || o.max_depth < 1 || o.min_leaf < 1 || o.templates < 1 || o.thresholds < 1 ||
      !(o.subset_fraction > 0 && o.subset_fraction <= 1))
    throw Error("HoughForest::train: invalid forest options");

  trees_.assign(o.trees, Tree{});
  std::vector<PatchStore> local(o.trees);
  std::mutex progress_mutex;
  TrainingProgress safe_progress;
  if (progress)
    safe_progress = [&](const TreeProgress& p) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(p);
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
  growTemplates();
}

void HoughForest::setDepthEps(float eps)
{
  eps_ = eps;
  growTemplates();
}

void HoughForest::growTemplates()
{
  const std::size_t cells = std::size_t(templates_.grid()) * templates_.grid();
  grown_.resize(templates_.size() * cells);
  for (std::size_t t = 0; t < templates_.size(); ++t)
    templates_.grownSlabs(int(t), eps_, &grown_[t * cells]);
}

float HoughForest::foregroundProbability(const std::vector<const Leaf*>& leaves)
{
  if (leaves.empty())
    return 1.f;
  float sum = 0;
  for (const Leaf* leaf : leaves)
    sum += leaf->foreground;
  return sum / float(leaves.size());
}

bool HoughForest::knowsBackground() const
{
  for (const Tree& tree : trees_)
    for (const Leaf& leaf : tree.leaves)
      if (leaf.foreground < 1.f)
        return true;
  return false;
}

void HoughForest::leaves(const PatchStore& query, int id, std::vector<const Leaf*>& out) const
{
  out.clear();
  // distance() indexes both histograms with the query's d and both cell grids with its G:
  // a store of another size would read out of bounds, so it is refused here.
  if (query.dims() != templates_.dims() || query.grid() != templates_.grid())
    throw Error("HoughForest::leaves: the query patches have d = " + std::to_string(query.dims()) + ", grid " +
                std::to_string(query.grid()) + " but the forest was trained for d = " +
                std::to_string(templates_.dims()) + ", grid " + std::to_string(templates_.grid()));
  if (id < 0 || std::size_t(id) >= query.size())
    throw Error("HoughForest::leaves: patch " + std::to_string(id) + " is not in the query store (" +
                std::to_string(query.size()) + " patches)");
  // The grown masks are missing only while a loader is between mutableTemplates() and
  // setDepthEps(): then the masks are grown test by test.
  const std::size_t cells = std::size_t(templates_.grid()) * templates_.grid();
  const bool grown = grown_.size() == templates_.size() * cells;
  for (const Tree& tree : trees_) {
    int node = 0;
    while (tree.nodes[node].leaf < 0) {
      const TreeNode& n = tree.nodes[node];
      const bool near = grown ? query.distanceAtMost(id, templates_.histogram(n.template_id),
                                                     &grown_[std::size_t(n.template_id) * cells], n.threshold)
                              : query.distance(id, templates_, n.template_id, eps_) <= n.threshold;
      node = near ? n.left : n.right;
    }
    out.push_back(&tree.leaves[tree.nodes[node].leaf]);
  }
}

} // namespace hocp::ml
