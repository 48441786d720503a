#include <hocp/registration/ihf.h>

#include <hocp/ml/mean_shift.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/stopwatch.h>

#include "parallel.h"
#include "patches_to_store.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

namespace hocp {

namespace {

using Clock = StageClock;

// The training views have the object centre on the optical axis. A target elsewhere in the
// image is seen along another ray: rotate the votes by the rotation taking +z to that ray.
Eigen::Matrix3f rayRotation(const Intrinsics& K, const Box& box)
{
  const Eigen::Vector3d ray =
      K.backproject(box.x + 0.5 * box.width - K.pixel_center, box.y + 0.5 * box.height - K.pixel_center, 1.0)
          .normalized();
  return Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), ray).toRotationMatrix().cast<float>();
}

struct Vote {
  std::vector<Eigen::Vector3f> centres;
  std::vector<Eigen::Quaternionf> rotations;
  std::vector<float> weights;
};

// The patches' foreground probabilities gathered per stride x stride cell of the box, and
// spread back over the cells' pixels (IhfResult::foreground). Idle when not `active`.
class ForegroundCells {
public:
  ForegroundCells(const Box& box, int stride, bool active)
    : box_(box), stride_(stride), cols_((box.width + stride - 1) / stride), active_(active)
  {
    if (active_) {
      sum_.assign(std::size_t(cols_) * ((box.height + stride - 1) / stride), 0.f);
      count_.assign(sum_.size(), 0);
    }
  }
  void add(int input, float foreground)
  {
    if (!active_)
      return;
    const std::size_t c = cell(input % box_.width, input / box_.width);
    sum_[c] += foreground;
    ++count_[c];
  }
  Image<float> perPixel() const
  {
    Image<float> out(box_.width, box_.height, std::numeric_limits<float>::quiet_NaN());
    for (int y = 0; y < box_.height; ++y)
      for (int x = 0; x < box_.width; ++x) {
        const std::size_t c = cell(x, y);
        if (count_[c])
          out(x, y) = sum_[c] / float(count_[c]);
      }
    return out;
  }

private:
  std::size_t cell(int x, int y) const { return std::size_t(y / stride_) * cols_ + x / stride_; }
  Box box_;
  int stride_, cols_;
  bool active_;
  std::vector<float> sum_;
  std::vector<int> count_;
};

// The soft mask of IhfOptions::foreground_mask: pixels the forest calls background go.
void dropBackground(const Image<float>& foreground, double threshold, std::vector<Eigen::Vector3f>& crop)
{
  const Eigen::Vector3f nan = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
  for (std::size_t i = 0; i < crop.size() && i < foreground.data.size(); ++i)
    if (foreground.data[i] < threshold) // NaN (no patch in the cell) compares false: kept
      crop[i] = nan;
}

} // namespace

bool removeClutter(const std::vector<Eigen::Vector3f>& in, const Box& box, const DepthImage& rendered,
                   const LabelImage& rendered_labels, const IhfOptions& o, std::vector<Eigen::Vector3f>& out)
{
  out = in;
  float gamma = std::numeric_limits<float>::infinity(), beta = 0;
  for (float z : rendered.data)
    if (z > 0) {
      gamma = std::min(gamma, z);
      beta = std::max(beta, z);
    }
  if (!(beta > 0) || in.size() != std::size_t(box.width) * box.height)
    return false;
  Image<std::uint8_t> sil;
  if (o.silhouette_mask) {
    sil = Image<std::uint8_t>(box.width, box.height, 0);
    const int r = std::max(0, o.silhouette_dilation);
    for (int y = 0; y < box.height; ++y)
      for (int x = 0; x < box.width; ++x)
        if (rendered_labels.inside(box.x + x, box.y + y) && rendered_labels(box.x + x, box.y + y))
          for (int dy = -r; dy <= r; ++dy)
            for (int dx = -r; dx <= r; ++dx)
              if (sil.inside(x + dx, y + dy))
                sil(x + dx, y + dy) = 1;
  }
  const Eigen::Vector3f nan = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
  for (std::size_t i = 0; i < in.size(); ++i) {
    const float z = in[i].z();
    const bool keep = std::isfinite(z) && z > gamma * o.psi1 && z < beta * o.psi2 &&
                      (!o.silhouette_mask || sil.data[i]);
    if (!keep)
      out[i] = nan;
  }
  return true;
}

double depthFit(const std::vector<Eigen::Vector3f>& crop, const Box& box, const DepthImage& rendered,
                double tolerance)
{
  if (crop.size() != std::size_t(box.width) * box.height || !(tolerance > 0))
    return 0;
  double sum = 0;
  std::size_t n = 0;
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      if (!rendered.inside(box.x + x, box.y + y))
        continue;
      const float zh = rendered(box.x + x, box.y + y);
      const float z = crop[std::size_t(y) * box.width + x].z();
      if (!(zh > 0) || !std::isfinite(z))
        continue;
      ++n;
      const double r = (z - zh) / tolerance;
      if (std::abs(r) < 1)
        sum += 1 - r * r;
    }
  return n ? sum / double(n) : 0.0;
}

namespace {
// One thread's share of an iteration (IhfOptions::threads): a range of the patches with
// their store and votes, and some of the hypotheses' renders.
struct Lane {
  ml::PatchStore query;
  detail::PatchPacker packer;
  std::vector<int> ids;
  std::vector<const ml::Leaf*> leaves;
  Vote votes;
  std::vector<std::pair<int, float>> foreground; // (crop pixel, probability) of each voting patch
  std::size_t patches = 0;                       // patches that voted
  DepthImage rendered;                           // a hypothesis inside the box
};

// The forest pass (method.md section 6) over patches [begin, end): packs them, sends each
// down the trees, and casts its leaves' votes (rotated onto the box's ray), each weighted
// by how much its leaf's patches were the object's.
void castVotes(const IhfModel& m, const PatchSet& patches, const BinTable& table, const std::vector<int>& centre_inputs,
               const std::vector<Eigen::Vector3f>& crop, const Eigen::Matrix3f& R_ray, std::size_t begin,
               std::size_t end, Lane& lane)
{
  const ml::PatchStore& templates = m.forest.templates();
  if (lane.query.dims() != templates.dims() || lane.query.grid() != templates.grid())
    lane.query = ml::PatchStore(templates.dims(), templates.grid());
  lane.query.clear();
  lane.packer.add(patches, begin, end, table, m.options.N, lane.query, lane.ids);
  const Eigen::Quaternionf q_ray(R_ray);
  Vote& v = lane.votes;
  v.centres.clear();
  v.rotations.clear();
  v.weights.clear();
  lane.foreground.clear();
  lane.patches = 0;
  for (std::size_t i = 0; i < lane.ids.size(); ++i) {
    if (lane.ids[i] < 0)
      continue;
    ++lane.patches;
    const int input = centre_inputs[begin + i];
    const Eigen::Vector3f p = crop[std::size_t(input)];
    m.forest.leaves(lane.query, lane.ids[i], lane.leaves);
    lane.foreground.emplace_back(input, ml::HoughForest::foregroundProbability(lane.leaves));
    // A leaf's votes count as much as its patches were the object's.
    for (const ml::Leaf* leaf : lane.leaves)
      for (const ml::Vote& vote : leaf->votes) {
        v.centres.push_back(p + R_ray * vote.offset);
        v.rotations.push_back(q_ray * vote.rotation);
        v.weights.push_back(leaf->weight * leaf->foreground);
      }
  }
}

// Renders hypotheses [begin, end) inside the box (all that depthFit() reads) and scores
// each by its fit.
void fitHypotheses(const ObjectRenderer& renderer, const std::vector<Eigen::Vector3f>& crop, const Box& box,
                   double tolerance, std::size_t begin, std::size_t end, std::vector<IhfHypothesis>& hyps,
                   DepthImage& rendered)
{
  const Box in_render{0, 0, box.width, box.height}; // the box's pixels start at (0, 0) of the render
  for (std::size_t i = begin; i < end; ++i) {
    renderer.renderBox(hyps[i].pose, box, rendered);
    hyps[i].score = hyps[i].fit = depthFit(crop, in_render, rendered, tolerance);
  }
}
} // namespace

struct IhfEstimator::Scratch {
  HoCPComputer computer;
  std::vector<Lane> lanes;
  Vote votes, near; // votes: every lane's, in patch order
};

struct IhfEstimator::ScratchPool {
  std::mutex mutex;
  std::vector<std::unique_ptr<Scratch>> free;

  std::unique_ptr<Scratch> take()
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (free.empty())
      return std::make_unique<Scratch>();
    auto s = std::move(free.back());
    free.pop_back();
    return s;
  }
  void give(std::unique_ptr<Scratch> s)
  {
    std::lock_guard<std::mutex> lock(mutex);
    free.push_back(std::move(s));
  }
};

IhfEstimator::IhfEstimator(std::shared_ptr<const IhfModel> model, const IhfOptions& options)
  : model_(std::move(model)), options_(options), pool_(std::make_shared<ScratchPool>())
{
  if (!model_ || model_->forest.empty())
    throw Error("IhfEstimator: no trained forest");
  // The crop's descriptors are computed with options.hocp.d bins and compared on the
  // forest's template grid: a forest built for another size cannot score them.
  const ml::PatchStore& t = model_->forest.templates();
  if (t.dims() != model_->options.hocp.d || t.grid() != model_->options.grid)
    throw Error("IhfEstimator: the forest was trained for d = " + std::to_string(t.dims()) + ", grid " +
                std::to_string(t.grid()) + " but the model is configured for d = " +
                std::to_string(model_->options.hocp.d) + ", grid " + std::to_string(model_->options.grid));
}

namespace {
Box checkedBox(const Box& box_in, int width, int height)
{
  if (box_in.width <= 0 || box_in.height <= 0)
    throw Error("the box " + std::to_string(box_in.x) + "," + std::to_string(box_in.y) + " is empty (" +
                std::to_string(box_in.width) + " x " + std::to_string(box_in.height) + ")");
  const Box box = box_in.clipped(width, height);
  if (box.empty())
    throw Error("the box " + std::to_string(box_in.x) + "," + std::to_string(box_in.y) + " " +
                std::to_string(box_in.width) + "x" + std::to_string(box_in.height) +
                " has no pixel inside the " + std::to_string(width) + "x" + std::to_string(height) + " image");
  return box;
}
} // namespace

IhfResult IhfEstimator::estimate(const DepthImage& depth, const Intrinsics& K, const Box& box_in) const
{
  try {
    K.validate();
    if (depth.width != K.width || depth.height != K.height)
      throw Error("depth image is " + std::to_string(depth.width) + "x" + std::to_string(depth.height) +
                  " but the intrinsics say " + std::to_string(K.width) + "x" + std::to_string(K.height));
    const Box box = checkedBox(box_in, depth.width, depth.height);
    return estimateCrop(depthToPoints(depth, K, box), K, box);
  }
  catch (const std::exception& e) {
    IhfResult res;
    res.error = e.what();
    return res;
  }
}

IhfResult IhfEstimator::estimate(const PointsView& organized, const Intrinsics& K, const Box& box_in) const
{
  try {
    K.validate();
    if (!organized.organized() || organized.width != K.width || organized.height != K.height)
      throw Error("the cloud must be organized with the intrinsics' size " + std::to_string(K.width) +
                  "x" + std::to_string(K.height) + " (got " + std::to_string(organized.width) + "x" +
                  std::to_string(organized.height) + ", " + std::to_string(organized.count) + " points)");
    const Box box = checkedBox(box_in, K.width, K.height);
    std::vector<Eigen::Vector3f> crop(std::size_t(box.width) * box.height,
                                      Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
    for (int y = 0; y < box.height; ++y)
      for (int x = 0; x < box.width; ++x) {
        const std::size_t i = std::size_t(box.y + y) * K.width + box.x + x;
        if (organized.valid(i))
          crop[std::size_t(y) * box.width + x] = organized[i];
      }
    return estimateCrop(std::move(crop), K, box);
  }
  catch (const std::exception& e) {
    IhfResult res;
    res.error = e.what();
    return res;
  }
}

IhfResult IhfEstimator::estimateCrop(std::vector<Eigen::Vector3f> crop, const Intrinsics& K, const Box& box) const
{
  const auto t_start = Clock::now();
  IhfResult res;
  const IhfModel& m = *model_;
  const IhfOptions& o = options_;
  try {
    o.validate();
    // Depth sanity: the model is in metres; depth in the wrong unit is 1000x off either
    // way (millimetres given as metres, or metres stored where millimetres were expected).
    std::vector<float> z;
    z.reserve(crop.size());
    for (const auto& p : crop)
      if (std::isfinite(p.z()) && p.z() > 0)
        z.push_back(p.z());
    if (z.empty())
      throw Error("the box holds no valid depth (empty or all-NaN crop)");
    std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
    checkDepthUnits(z[z.size() / 2], "the depth in the box");
    // Points on a line (a one-pixel-wide box) or at one point hold no surface to describe:
    // refuse them by the second principal spread, relative to the object's size.
    {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (const auto& p : crop)
        if (std::isfinite(p.z()) && p.z() > 0)
          mean += p.cast<double>();
      mean /= double(z.size());
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (const auto& p : crop)
        if (std::isfinite(p.z()) && p.z() > 0) {
          const Eigen::Vector3d d = p.cast<double>() - mean;
          cov += d * d.transpose();
        }
      cov /= double(z.size());
      const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly)
                                     .eigenvalues(); // ascending
      const double spread = std::sqrt(std::max(0.0, ev[1]));
      if (!ev.allFinite() || !(spread >= 0.005 * m.info.diameter))
        throw Error("the " + std::to_string(z.size()) + " points in the box lie on a line or at one point (" +
                    std::to_string(spread * 1e3) + " mm across it): no surface to register");
    }

    const std::vector<Eigen::Vector3f> original = std::move(crop);
    std::vector<Eigen::Vector3f> current = original;
    const Eigen::Matrix3f R_ray = o.ray_correction ? rayRotation(K, box) : Eigen::Matrix3f::Identity();
    const double phi = m.info.diameter;
    const Eigen::Vector3f c_m = m.info.centre.cast<float>();

    // Working memory from the pool, returned on every exit path.
    std::unique_ptr<Scratch> scratch = pool_->take();
    struct GiveBack {
      ScratchPool& pool;
      std::unique_ptr<Scratch>& s;
      ~GiveBack() { pool.give(std::move(s)); }
    } give_back{*pool_, scratch};
    HoCPComputer& computer = scratch->computer;
    computer.normalization.N = m.options.N;
    computer.normalization.scale = 1.0;
    computer.normalization.depth_gate = o.depth_gate;
    computer.normalization.phi = phi;
    computer.hocp = m.options.hocp;
    computer.hocp.keep_members = true;
    if (o.solver)
      computer.hocp.solver = *o.solver;
    ml::MeanShiftOptions ts, rs;
    ts.sigma = o.translation_sigma * phi;
    ts.max_seeds = 16;
    rs.sigma = o.rotation_sigma_deg * M_PI / 180.0;
    rs.max_seeds = 12;
    // Hypotheses are rendered as the training views were (mesh or point cloud).
    const std::unique_ptr<ObjectRenderer> renderer = m.renderer(K);
    DepthImage rendered;                // the output hypothesis, whole image, for clutter removal
    LabelImage rendered_labels;
    std::vector<std::vector<IhfHypothesis>> tops;
    std::vector<IhfHypothesis> pool_extras; // further rotation modes of every iteration
    std::vector<Lane>& lanes = scratch->lanes;
    const std::size_t most_lanes = std::size_t(detail::threadsFor(o.threads, std::size_t(-1)));
    if (lanes.size() < most_lanes)
      lanes.resize(most_lanes);

    IhfStop stop = IhfStop::Lost; // unless the loop ends by k or by convergence
    for (int k = 0; k <= o.iterations; ++k) {
      const auto t_it = Clock::now();
      IhfIteration it;
      for (const auto& p : current)
        it.pixels += std::isfinite(p.z());
      if (it.pixels == 0)
        break; // clutter removal left nothing: keep the previous hypothesis
      try {
        computer.computeStride(PointsView::of(current, box.width, box.height), o.stride);
      }
      catch (const Error&) {
        if (k == 0)
          throw;
        break;
      }
      it.seconds_features = secondsSince(t_it);
      const auto t_forest = Clock::now();
      const PatchSet& patches = computer.patches();
      it.control_points = computer.lattice().size();
      it.object_scale = computer.cloud().extent.maxCoeff();
      // The patches in contiguous ranges, one per thread; gathered in order, the votes are
      // those of one thread.
      const BinTable& table = computer.extractor().table(patches.window, m.options.N);
      const int n_lanes = detail::threadsFor(o.threads, patches.n);
      detail::forChunks(n_lanes, patches.n, [&](int c, std::size_t begin, std::size_t end) {
        castVotes(m, patches, table, computer.centreInputs(), current, R_ray, begin, end, lanes[std::size_t(c)]);
      });
      ForegroundCells cells(box, o.stride, k == 0);
      for (int c = 0; c < n_lanes; ++c) {
        it.patches += lanes[std::size_t(c)].patches;
        for (const auto& [input, foreground] : lanes[std::size_t(c)].foreground)
          cells.add(input, foreground);
      }
      if (n_lanes > 1) {
        Vote& all = scratch->votes;
        all.centres.clear();
        all.rotations.clear();
        all.weights.clear();
        for (int c = 0; c < n_lanes; ++c) {
          const Vote& v = lanes[std::size_t(c)].votes;
          all.centres.insert(all.centres.end(), v.centres.begin(), v.centres.end());
          all.rotations.insert(all.rotations.end(), v.rotations.begin(), v.rotations.end());
          all.weights.insert(all.weights.end(), v.weights.begin(), v.weights.end());
        }
      }
      const Vote& votes = n_lanes > 1 ? scratch->votes : lanes[0].votes;
      if (k == 0)
        res.foreground = cells.perPixel();
      if (it.patches == 0) {
        if (k == 0)
          throw Error("no valid patch in the crop");
        break;
      }
      it.seconds_forest = secondsSince(t_forest);
      const auto t_modes = Clock::now();
      const auto tmodes = ml::translationModes(votes.centres, votes.weights, ts);
      if (tmodes.empty()) {
        if (k == 0)
          throw Error("the forest cast no vote");
        break;
      }
      // One hypothesis per translation mode (top-k), each with its rotation mode.
      std::vector<IhfHypothesis> hyps, extras; // extras: only for the pool
      std::size_t n_first = 0; // hypotheses of the strongest centre (hyps[0, n_first))
      Vote& near = scratch->near;
      for (std::size_t t = 0; t < tmodes.size() && int(hyps.size()) < std::max(1, o.top_k); ++t) {
        near.rotations.clear();
        near.weights.clear();
        const double r2 = std::pow(2.0 * ts.sigma, 2);
        for (std::size_t i = 0; i < votes.centres.size(); ++i)
          if ((votes.centres[i] - tmodes[t].position).squaredNorm() < r2) {
            near.rotations.push_back(votes.rotations[i]);
            near.weights.push_back(votes.weights[i]);
          }
        // Bound the rotation search: an even subsample of at most 4000 votes.
        if (near.rotations.size() > 4000) {
          const double step = double(near.rotations.size()) / 4000.0;
          for (std::size_t j = 0; j < 4000; ++j) {
            near.rotations[j] = near.rotations[std::size_t(j * step)];
            near.weights[j] = near.weights[std::size_t(j * step)];
          }
          near.rotations.resize(4000);
          near.weights.resize(4000);
        }
        // Secondary hypotheses get fewer seeds: only the best one needs the full search.
        ml::MeanShiftOptions rst = rs;
        if (t > 0)
          rst.max_seeds = 4;
        const auto rmodes = ml::rotationModes(near.rotations, near.weights, rst);
        // With verification the strongest centre also tries its next rotation modes.
        const std::size_t n_rot = o.verify && t == 0 ? std::size_t(std::max(1, o.verify_rotations)) : 1;
        for (std::size_t r = 0; r < rmodes.size() && r < std::max(n_rot, std::size_t(std::max(0, o.pool_rotations))); ++r) {
          IhfHypothesis h;
          const Eigen::Matrix3f R = rmodes[r].rotation.toRotationMatrix();
          h.pose.linear() = R.cast<double>();
          h.pose.translation() = (tmodes[t].position - R * c_m).cast<double>();
          h.votes = h.score = tmodes[t].mass / double(it.patches);
          (r < n_rot ? hyps : extras).push_back(h);
        }
        if (n_first == 0) // the first centre that yields a rotation
          n_first = hyps.size();
      }
      if (hyps.empty()) {
        if (k == 0)
          throw Error("no rotation mode");
        break;
      }
      if (o.verify) {
        // Every hypothesis is scored by its fit, but only the rotations of the strongest
        // centre are re-ranked by it: other centres can fit background (a pose sunk into
        // the table fits the table) better than a coarse pose fits the object.
        const auto t_verify = Clock::now();
        const int n_lanes = detail::threadsFor(o.threads, hyps.size());
        detail::forChunks(n_lanes, hyps.size(), [&](int c, std::size_t begin, std::size_t end) {
          fitHypotheses(*renderer, original, box, o.verify_tolerance * phi, begin, end, hyps,
                        lanes[std::size_t(c)].rendered);
        });
        std::stable_sort(hyps.begin(), hyps.begin() + n_first,
                         [](const auto& a, const auto& b) { return a.fit > b.fit; });
        it.seconds_verify = secondsSince(t_verify);
      }
      it.seconds_modes = secondsSince(t_modes);
      it.pose = hyps[0].pose;
      it.score = hyps[0].score;
      it.seconds = secondsSince(t_it);
      res.iterations.push_back(it);
      tops.push_back(hyps);
      pool_extras.insert(pool_extras.end(), extras.begin(), extras.end());
      if (k == o.iterations) {
        stop = IhfStop::Iterations;
        break;
      }

      // Clutter removal (paper eq. 10) with the hypothesis rendered by the training renderer.
      const auto t_removal = Clock::now();
      // The whole image: the depth gate's range comes from all of the render (eq. 10).
      renderer->render(it.pose, rendered, &rendered_labels);
      std::vector<Eigen::Vector3f> next;
      const bool removed = removeClutter(o.removal == ClutterRemoval::Fresh ? original : current, box, rendered,
                                         rendered_labels, o, next);
      if (removed && k == 0 && o.foreground_mask > 0)
        dropBackground(res.foreground, o.foreground_mask, next);
      res.iterations.back().seconds_removal = secondsSince(t_removal);
      if (!removed)
        break; // the hypothesis is not in view: nothing to filter with
      // The same crop again gives the same (deterministic) hypothesis: the refinement has
      // converged, so the remaining iterations repeat this one without recomputing it.
      // With converge_fraction > 0, a crop that changed in fewer than that fraction of its
      // valid pixels counts as the same.
      std::size_t changed = 0;
      for (std::size_t i = 0; i < next.size(); ++i)
        changed += std::isfinite(next[i].z()) != std::isfinite(current[i].z());
      if (double(changed) <= o.converge_fraction * double(it.pixels)) {
        while (int(res.iterations.size()) <= o.iterations) {
          IhfIteration repeat = res.iterations.back();
          repeat.seconds = repeat.seconds_features = repeat.seconds_forest = repeat.seconds_modes = 0;
          repeat.seconds_verify = 0;
          repeat.seconds_removal = 0;
          res.iterations.push_back(repeat);
          tops.push_back(tops.back());
        }
        stop = IhfStop::Converged;
        break;
      }
      current.swap(next);
    }
    if (res.iterations.empty())
      throw Error("no hypothesis");
    std::size_t out = res.iterations.size() - 1;
    if (o.output_best)
      for (std::size_t k = 0; k < res.iterations.size(); ++k)
        if (res.iterations[k].score > res.iterations[out].score)
          out = k;
    if (!res.iterations[out].pose.matrix().allFinite())
      throw Error("the pose is not finite (degenerate crop)");
    res.pose = res.iterations[out].pose;
    res.score = res.iterations[out].score;
    res.top = tops[out];
    res.pool = tops[out];
    for (std::size_t k = 0; k < tops.size(); ++k)
      if (k != out && (k == 0 || tops[k - 1].empty() || tops[k][0].pose.matrix() != tops[k - 1][0].pose.matrix()))
        res.pool.insert(res.pool.end(), tops[k].begin(), tops[k].end()); // (not the converged repeats)
    res.pool.insert(res.pool.end(), pool_extras.begin(), pool_extras.end());
    res.kept = Image<std::uint8_t>(box.width, box.height, 0);
    for (std::size_t i = 0; i < current.size(); ++i)
      res.kept.data[i] = std::isfinite(current[i].z());
    res.ok = true;
    res.stop = stop;
  }
  catch (const std::exception& e) {
    res.ok = false;
    res.error = e.what();
  }
  res.seconds = secondsSince(t_start);
  return res;
}

} // namespace hocp
