#include <hocp/registration/clutter_removal.h>
#include <hocp/registration/ihf_estimator.h>

#include <hocp/ml/mean_shift.h>
#include <hocp/render/cloud_renderer.h>
#include <hocp/render/rasterizer.h>
#include <hocp/core/stopwatch.h>

#include "parallel.h"
#include "patches_to_store.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cstdio>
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
    const bool keep =
        std::isfinite(z) && z > gamma * o.psi1 && z < beta * o.psi2 && (!o.silhouette_mask || sil.data[i]);
    if (!keep)
      out[i] = nan;
  }
  return true;
}

double depthFit(const std::vector<Eigen::Vector3f>& crop, const Box& box, const DepthImage& rendered, double tolerance)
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

// One estimate()'s working memory (pooled by the estimator, IhfEstimator::Scratch).
struct Work {
  HoCPComputer computer;
  std::vector<Lane> lanes;
  Vote votes, near; // votes: every lane's, in patch order
};
} // namespace

struct IhfEstimator::Scratch : Work {};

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
                std::to_string(box_in.width) + "x" + std::to_string(box_in.height) + " has no pixel inside the " +
                std::to_string(width) + "x" + std::to_string(height) + " image");
  return box;
}
} // namespace

const char* ihfStopName(IhfStop stop)
{
  switch (stop) {
  case IhfStop::Failed:
    return "failed";
  case IhfStop::Iterations:
    return "iterations";
  case IhfStop::Converged:
    return "converged";
  case IhfStop::Lost:
    return "lost";
  case IhfStop::HeldBack:
    return "held back";
  }
  return "?";
}

std::string implausibleScale(const IhfModel& model, double median_depth, const Box& box, const Intrinsics& K)
{
  const auto& radii = model.options.views.radii;
  char buf[400];
  if (!radii.empty() && median_depth > 0) {
    const double nearest = *std::min_element(radii.begin(), radii.end());
    const double farthest = *std::max_element(radii.begin(), radii.end());
    if (median_depth > 10 * farthest || median_depth < nearest / 10) {
      std::snprintf(buf, sizeof buf,
                    "the depth in the box (median %.3f m) is over ten times %s than the distances the forest "
                    "was trained at (%.2f-%.2f m): depth in another unit (a wrong depth scale)?",
                    median_depth, median_depth > farthest ? "farther" : "nearer", nearest, farthest);
      return buf;
    }
  }
  const double diameter = model.info.diameter;
  const double extent = std::max(box.width / K.fx, box.height / K.fy) * median_depth; // metres at that depth
  if (diameter > 0 && (extent > 5 * diameter || extent < diameter / 10)) {
    std::snprintf(buf, sizeof buf,
                  "the box is %.3f m across at the depth in it (%.3f m), %.1f times the object's %.3f m "
                  "diameter: depth in another unit, or a box for another object?",
                  extent, median_depth, extent / diameter, diameter);
    return buf;
  }
  return {};
}

namespace {

// The box's points of a depth image, the box clipped to it. \throws hocp::Error naming what
// is wrong: the intrinsics, their size against the image's, or the box.
std::vector<Eigen::Vector3f> depthCrop(const DepthImage& depth, const Intrinsics& K, const Box& box_in, Box& box)
{
  K.validate();
  if (depth.width != K.width || depth.height != K.height)
    throw Error("depth image is " + std::to_string(depth.width) + "x" + std::to_string(depth.height) +
                " but the intrinsics say " + std::to_string(K.width) + "x" + std::to_string(K.height));
  box = checkedBox(box_in, depth.width, depth.height);
  return depthToPoints(depth, K, box);
}

// The box's points of an organized point image, the box clipped to it (NaN where no
// point). \throws hocp::Error for a cloud that is not organized at the intrinsics' size.
std::vector<Eigen::Vector3f> organizedCrop(const PointsView& organized, const Intrinsics& K, const Box& box_in,
                                           Box& box)
{
  K.validate();
  if (!organized.organized() || organized.width != K.width || organized.height != K.height)
    throw Error("the cloud must be organized with the intrinsics' size " + std::to_string(K.width) + "x" +
                std::to_string(K.height) + " (got " + std::to_string(organized.width) + "x" +
                std::to_string(organized.height) + ", " + std::to_string(organized.count) + " points)");
  box = checkedBox(box_in, K.width, K.height);
  std::vector<Eigen::Vector3f> crop(std::size_t(box.width) * box.height,
                                    Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      const std::size_t i = std::size_t(box.y + y) * K.width + box.x + x;
      if (organized.valid(i))
        crop[std::size_t(y) * box.width + x] = organized[i];
    }
  return crop;
}

} // namespace

IhfResult IhfEstimator::estimate(const DepthImage& depth, const Intrinsics& K, const Box& box_in) const
{
  try {
    Box box;
    std::vector<Eigen::Vector3f> crop = depthCrop(depth, K, box_in, box);
    return estimateCrop(std::move(crop), K, box);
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
    Box box;
    std::vector<Eigen::Vector3f> crop = organizedCrop(organized, K, box_in, box);
    return estimateCrop(std::move(crop), K, box);
  }
  catch (const std::exception& e) {
    IhfResult res;
    res.error = e.what();
    return res;
  }
}

namespace {

// Refuses a crop with nothing to register: depth in the wrong unit (the model is in metres;
// millimetres given as metres are 1000x off either way), or points on a line (a one-pixel
// box) or at one point, by the second principal spread relative to the object's size.
/** \returns the crop's median depth. */
double checkCrop(const std::vector<Eigen::Vector3f>& crop, double diameter)
{
  std::vector<float> z;
  z.reserve(crop.size());
  for (const auto& p : crop)
    if (std::isfinite(p.z()) && p.z() > 0)
      z.push_back(p.z());
  if (z.empty())
    throw Error("the box holds no valid depth (empty or all-NaN crop)");
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  const double median = z[z.size() / 2];
  checkDepthUnits(median, "the depth in the box");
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
  const Eigen::Vector3d ev =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly).eigenvalues(); // ascending
  const double spread = std::sqrt(std::max(0.0, ev[1]));
  if (!ev.allFinite() || !(spread >= 0.005 * diameter))
    throw Error("the " + std::to_string(z.size()) + " points in the box lie on a line or at one point (" +
                std::to_string(spread * 1e3) + " mm across it): no surface to register");
  return median;
}

// A stage found nothing to go on (no patch, no vote, no mode, no pixel left): the first
// iteration's error, a later iteration's end (IhfStop::Lost). Other errors fail the call.
struct NothingFound : Error {
  explicit NothingFound(const std::string& what) : Error(what) {}
};

// What every stage of one estimate() reads, set once per call.
struct Setting {
  const IhfModel& m;
  const IhfOptions& o;
  const Box& box;
  const ObjectRenderer& renderer; // hypotheses are rendered as the training views were
  Eigen::Matrix3f R_ray;          // IhfOptions::ray_correction, else identity
  double phi;                     // the object's diameter
  Eigen::Vector3f c_m;            // its centre, model frame
  ml::MeanShiftOptions translation, rotation;

  Setting(const IhfModel& model, const IhfOptions& options, const Intrinsics& K, const Box& b, const ObjectRenderer& r)
      : m(model), o(options), box(b), renderer(r),
        R_ray(options.ray_correction ? rayRotation(K, b) : Eigen::Matrix3f::Identity()), phi(model.info.diameter),
        c_m(model.info.centre.cast<float>())
  {
    translation.sigma = o.translation_sigma * phi;
    translation.max_seeds = 16;
    rotation.sigma = o.rotation_sigma_deg * M_PI / 180.0;
    rotation.max_seeds = 12;
  }
};

// The HoCP settings of the forest, as the crop is described at test time (scale 1).
void configure(HoCPComputer& computer, const Setting& s)
{
  computer.normalization.N = s.m.options.N;
  computer.normalization.scale = 1.0;
  computer.normalization.depth_gate = s.o.depth_gate;
  computer.normalization.phi = s.phi;
  computer.hocp = s.m.options.hocp;
  computer.hocp.keep_members = true;
  if (s.o.solver)
    computer.hocp.solver = *s.o.solver;
}

// One call's working memory: the forest's HoCP settings, and a lane per thread it may use.
void prepare(Work& w, const Setting& s)
{
  configure(w.computer, s);
  const std::size_t most_lanes = std::size_t(detail::threadsFor(s.o.threads, std::size_t(-1)));
  if (w.lanes.size() < most_lanes)
    w.lanes.resize(most_lanes);
}

// One call's session: working memory taken from the estimator's pool (given back on every
// exit), the renderer for the call's intrinsics, and the Setting every stage reads.
template <class Pool, class Scratch>
class Session {
public:
  Session(Pool& pool, const IhfModel& model, const IhfOptions& o, const Intrinsics& K, const Box& box)
      : pool_(pool), scratch_(pool.take()), renderer_(model.renderer(K)), setting(model, o, K, box, *renderer_)
  {
    prepare(*scratch_, setting);
  }
  ~Session() { pool_.give(std::move(scratch_)); }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  Work& work() { return *scratch_; }

private:
  Pool& pool_;
  std::unique_ptr<Scratch> scratch_;
  std::unique_ptr<ObjectRenderer> renderer_;

public:
  const Setting setting;
};

// The forest pass over the described crop: the patches in contiguous ranges, one per
// thread, their votes gathered in order (those of one thread). At iteration 0 it also
// gives IhfResult::foreground. \throws NothingFound when no patch votes.
const Vote& voteOnCrop(const Setting& s, Work& w, const std::vector<Eigen::Vector3f>& current, int k, IhfIteration& it,
                       IhfResult& res)
{
  const HoCPComputer& computer = w.computer;
  const PatchSet& patches = computer.patches();
  const BinTable& table = w.computer.extractor().table(patches.window, s.m.options.N);
  const int n_lanes = detail::threadsFor(s.o.threads, patches.n);
  detail::forChunks(n_lanes, patches.n, [&](int c, std::size_t begin, std::size_t end) {
    castVotes(s.m, patches, table, computer.centreInputs(), current, s.R_ray, begin, end, w.lanes[std::size_t(c)]);
  });
  ForegroundCells cells(s.box, s.o.stride, k == 0);
  for (int c = 0; c < n_lanes; ++c) {
    it.patches += w.lanes[std::size_t(c)].patches;
    for (const auto& [input, foreground] : w.lanes[std::size_t(c)].foreground)
      cells.add(input, foreground);
  }
  if (n_lanes > 1) {
    Vote& all = w.votes;
    all.centres.clear();
    all.rotations.clear();
    all.weights.clear();
    for (int c = 0; c < n_lanes; ++c) {
      const Vote& v = w.lanes[std::size_t(c)].votes;
      all.centres.insert(all.centres.end(), v.centres.begin(), v.centres.end());
      all.rotations.insert(all.rotations.end(), v.rotations.begin(), v.rotations.end());
      all.weights.insert(all.weights.end(), v.weights.begin(), v.weights.end());
    }
  }
  if (k == 0)
    res.foreground = cells.perPixel();
  if (it.patches == 0)
    throw NothingFound("no valid patch in the crop");
  return n_lanes > 1 ? w.votes : w.lanes[0].votes;
}

// Mean shift: one hypothesis per translation mode (top-k), each with its rotation mode;
// the strongest centre also keeps its next rotation modes for verification, and every
// centre its further modes for the pool (`extras`). \return how many of `hyps` are the
// strongest centre's. \throws NothingFound when there is no mode.
std::size_t findHypotheses(const Setting& s, Work& w, const Vote& votes, const IhfIteration& it,
                           std::vector<IhfHypothesis>& hyps, std::vector<IhfHypothesis>& extras)
{
  const IhfOptions& o = s.o;
  const auto tmodes = ml::translationModes(votes.centres, votes.weights, s.translation);
  if (tmodes.empty())
    throw NothingFound("the forest cast no vote");
  std::size_t n_first = 0; // hypotheses of the strongest centre (hyps[0, n_first))
  Vote& near = w.near;
  for (std::size_t t = 0; t < tmodes.size() && int(hyps.size()) < std::max(1, o.top_k); ++t) {
    near.rotations.clear();
    near.weights.clear();
    const double r2 = std::pow(2.0 * s.translation.sigma, 2);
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
    ml::MeanShiftOptions rst = s.rotation;
    if (t > 0)
      rst.max_seeds = 4;
    const auto rmodes = ml::rotationModes(near.rotations, near.weights, rst);
    // With verification the strongest centre also tries its next rotation modes.
    const std::size_t n_rot = o.verify && t == 0 ? std::size_t(std::max(1, o.verify_rotations)) : 1;
    for (std::size_t r = 0; r < rmodes.size() && r < std::max(n_rot, std::size_t(std::max(0, o.pool_rotations))); ++r) {
      IhfHypothesis h;
      const Eigen::Matrix3f R = rmodes[r].rotation.toRotationMatrix();
      h.pose.linear() = R.cast<double>();
      h.pose.translation() = (tmodes[t].position - R * s.c_m).cast<double>();
      h.votes = h.score = tmodes[t].mass / double(it.patches);
      (r < n_rot ? hyps : extras).push_back(h);
    }
    if (n_first == 0) // the first centre that yields a rotation
      n_first = hyps.size();
  }
  if (hyps.empty())
    throw NothingFound("no rotation mode");
  return n_first;
}

// Verification: every hypothesis is scored by its depth fit to the original crop, but only
// the rotations of the strongest centre are re-ranked by it: other centres can fit
// background (a pose sunk into the table fits the table) better than a coarse pose fits
// the object.
void verifyHypotheses(const Setting& s, Work& w, const std::vector<Eigen::Vector3f>& original, std::size_t n_first,
                      std::vector<IhfHypothesis>& hyps)
{
  const int n_lanes = detail::threadsFor(s.o.threads, hyps.size());
  detail::forChunks(n_lanes, hyps.size(), [&](int c, std::size_t begin, std::size_t end) {
    fitHypotheses(s.renderer, original, s.box, s.o.verify_tolerance * s.phi, begin, end, hyps,
                  w.lanes[std::size_t(c)].rendered);
  });
  std::stable_sort(hyps.begin(), hyps.begin() + std::ptrdiff_t(n_first),
                   [](const auto& a, const auto& b) { return a.fit > b.fit; });
}

// One iteration on the current crop: features, the forest's votes, the hypotheses and
// their verification; it.pose is the best. \throws NothingFound when a stage finds nothing.
std::vector<IhfHypothesis> iterate(const Setting& s, Work& w, const std::vector<Eigen::Vector3f>& original,
                                   const std::vector<Eigen::Vector3f>& current, int k, IhfIteration& it,
                                   std::vector<IhfHypothesis>& extras, IhfResult& res)
{
  const auto t_it = Clock::now();
  it.seen = Image<std::uint8_t>(s.box.width, s.box.height, 0);
  for (std::size_t i = 0; i < current.size(); ++i)
    if (std::isfinite(current[i].z())) {
      ++it.pixels;
      it.seen.data[i] = 1;
    }
  if (it.pixels == 0)
    throw NothingFound("clutter removal left no pixel");
  try {
    w.computer.computeStride(PointsView::of(current, s.box.width, s.box.height), s.o.stride);
  }
  catch (const Error& e) { // normalisation found no point to keep, or a degenerate crop
    throw NothingFound(e.what());
  }
  it.seconds_features = secondsSince(t_it);
  it.control_points = w.computer.lattice().size();
  it.object_scale = w.computer.cloud().extent.maxCoeff();

  const auto t_forest = Clock::now();
  const Vote& votes = voteOnCrop(s, w, current, k, it, res);
  it.seconds_forest = secondsSince(t_forest);

  const auto t_modes = Clock::now();
  std::vector<IhfHypothesis> hyps;
  const std::size_t n_first = findHypotheses(s, w, votes, it, hyps, extras);
  if (s.o.verify) {
    const auto t_verify = Clock::now();
    verifyHypotheses(s, w, original, n_first, hyps);
    it.seconds_verify = secondsSince(t_verify);
  }
  it.seconds_modes = secondsSince(t_modes);
  it.pose = hyps[0].pose;
  it.score = hyps[0].score;
  it.seconds = secondsSince(t_it);
  return hyps;
}

// What clutter removal did to the crop.
enum class Removal {
  Changed,  ///< the next iteration has another crop
  Settled,  ///< it changed at most IhfOptions::converge_fraction of the valid pixels
  OutOfView ///< the hypothesis renders nothing: nothing to filter with
};

// Clutter removal (paper eq. 10) with the iteration's hypothesis, rendered whole (the
// depth gate's range comes from all of the render); `current` becomes the next crop.
Removal removeClutterAfter(const Setting& s, int k, const std::vector<Eigen::Vector3f>& original,
                           std::vector<Eigen::Vector3f>& current, IhfIteration& it, const Image<float>& foreground,
                           DepthImage& rendered, LabelImage& rendered_labels)
{
  const auto t_removal = Clock::now();
  s.renderer.render(it.pose, rendered, &rendered_labels);
  std::vector<Eigen::Vector3f> next;
  const bool removed = removeClutter(s.o.removal == ClutterRemoval::Fresh ? original : current, s.box, rendered,
                                     rendered_labels, s.o, next);
  if (removed && k == 0 && s.o.foreground_mask > 0)
    dropBackground(foreground, s.o.foreground_mask, next);
  it.seconds_removal = secondsSince(t_removal);
  if (!removed)
    return Removal::OutOfView;
  std::size_t changed = 0;
  for (std::size_t i = 0; i < next.size(); ++i)
    changed += std::isfinite(next[i].z()) != std::isfinite(current[i].z());
  if (double(changed) <= s.o.converge_fraction * double(it.pixels))
    return Removal::Settled;
  current.swap(next);
  return Removal::Changed;
}

// Iterations first..last (method.md section 6), each after the first on the crop that the
// clutter removal with the one before leaves; their tops and further modes are appended.
// Ends with res.stop set: Iterations after the k-th, HeldBack after an earlier `last`,
// Converged when the crop settles (the rest are copies), Lost when an iteration finds
// nothing or its hypothesis leaves the view. \throws NothingFound when iteration 0 does.
void runIterations(const Setting& s, Work& w, const std::vector<Eigen::Vector3f>& original,
                   std::vector<Eigen::Vector3f>& current, int first, int last,
                   std::vector<std::vector<IhfHypothesis>>& tops, std::vector<IhfHypothesis>& pool_extras,
                   IhfResult& res)
{
  DepthImage rendered; // the previous hypothesis, whole image, for clutter removal
  LabelImage rendered_labels;
  for (int k = first; k <= last; ++k) {
    if (k > 0) {
      const Removal removal = removeClutterAfter(s, k - 1, original, current, res.iterations.back(), res.foreground,
                                                 rendered, rendered_labels);
      if (removal == Removal::OutOfView) {
        res.stop = IhfStop::Lost;
        return;
      }
      // The same crop again gives the same (deterministic) hypothesis: the refinement has
      // converged, so the remaining iterations repeat this one without recomputing it.
      if (removal == Removal::Settled) {
        while (int(res.iterations.size()) <= s.o.iterations) {
          IhfIteration repeat = res.iterations.back();
          repeat.seconds = repeat.seconds_features = repeat.seconds_forest = repeat.seconds_modes = 0;
          repeat.seconds_verify = repeat.seconds_removal = 0;
          res.iterations.push_back(repeat);
          tops.push_back(tops.back());
        }
        res.stop = IhfStop::Converged;
        return;
      }
    }
    IhfIteration it;
    std::vector<IhfHypothesis> extras;
    try {
      tops.push_back(iterate(s, w, original, current, k, it, extras, res));
    }
    catch (const NothingFound&) {
      if (k == 0)
        throw;                  // no pose at all
      res.stop = IhfStop::Lost; // a refinement found nothing: keep the iterations before
      return;
    }
    res.iterations.push_back(it);
    pool_extras.insert(pool_extras.end(), extras.begin(), extras.end());
  }
  res.stop = last == s.o.iterations ? IhfStop::Iterations : IhfStop::HeldBack;
}

// Depth seeds (IhfOptions::depth_seeds): the box's points within a diameter of a depth
// behind its median, for a target behind an occluder, voted on once each. \returns each
// seed's best hypotheses (IhfOptions::seed_hypotheses), seed by seed.
std::vector<IhfHypothesis> voteFromDepthSeeds(const Setting& s, Work& w, const std::vector<Eigen::Vector3f>& original,
                                              double median_depth)
{
  std::vector<IhfHypothesis> out;
  for (int j = 1; j <= s.o.depth_seeds; ++j) {
    const double centre = median_depth + j * s.o.seed_step * s.phi;
    std::vector<Eigen::Vector3f> seeded = original;
    std::size_t kept = 0;
    for (auto& p : seeded) {
      if (std::isfinite(p.z()) && std::abs(double(p.z()) - centre) < s.phi)
        ++kept;
      else
        p.setConstant(std::numeric_limits<float>::quiet_NaN());
    }
    if (kept < 0.01 * double(original.size()))
      continue; // nothing there (the box's far end)
    IhfIteration it;
    std::vector<IhfHypothesis> extras;
    IhfResult unused; // (the foreground map is iteration 0's)
    try {
      std::vector<IhfHypothesis> hyps = iterate(s, w, seeded, seeded, 1, it, extras, unused);
      hyps.insert(hyps.end(), extras.begin(), extras.end());
      hyps.resize(std::min(hyps.size(), std::size_t(s.o.seed_hypotheses)));
      out.insert(out.end(), hyps.begin(), hyps.end());
    }
    catch (const NothingFound&) {
      continue; // no vote from this depth
    }
  }
  return out;
}

// IhfResult::kept: the box's pixels the last crop still holds.
Image<std::uint8_t> keptMask(const std::vector<Eigen::Vector3f>& current, const Box& box)
{
  Image<std::uint8_t> kept(box.width, box.height, 0);
  for (std::size_t i = 0; i < current.size() && i < kept.data.size(); ++i)
    kept.data[i] = std::isfinite(current[i].z());
  return kept;
}

// The output: the best-scoring iteration (or the last, IhfOptions::output_best), its top-k,
// and the pool of every iteration's hypotheses (not the converged repeats).
void chooseOutput(const IhfOptions& o, const std::vector<std::vector<IhfHypothesis>>& tops,
                  const std::vector<IhfHypothesis>& seeded, const std::vector<IhfHypothesis>& pool_extras,
                  IhfResult& res)
{
  if (res.iterations.empty())
    throw Error("no hypothesis");
  std::size_t out = res.iterations.size() - 1;
  if (o.output_best)
    for (std::size_t k = 0; k < res.iterations.size(); ++k)
      if (res.iterations[k].score > res.iterations[out].score)
        out = k;
  if (!res.iterations[out].pose.matrix().allFinite())
    throw Error("the pose is not finite (degenerate crop)");
  res.output_iteration = out;
  res.pose = res.iterations[out].pose;
  res.score = res.iterations[out].score;
  res.top = tops[out];
  res.pool = tops[out];
  res.pool.insert(res.pool.end(), seeded.begin(), seeded.end()); // before a refinement's cap cuts them
  res.seeded = seeded.size();
  for (std::size_t k = 0; k < tops.size(); ++k)
    if (k != out && (k == 0 || tops[k - 1].empty() || tops[k][0].pose.matrix() != tops[k - 1][0].pose.matrix()))
      res.pool.insert(res.pool.end(), tops[k].begin(), tops[k].end());
  res.pool.insert(res.pool.end(), pool_extras.begin(), pool_extras.end());
}

} // namespace

IhfResult IhfEstimator::estimateCrop(std::vector<Eigen::Vector3f> crop, const Intrinsics& K, const Box& box) const
{
  const auto t_start = Clock::now();
  IhfResult res;
  const IhfOptions& o = options_;
  try {
    o.validate();
    const double median_depth = checkCrop(crop, model_->info.diameter);
    res.warning = implausibleScale(*model_, median_depth, box, K);
    const std::vector<Eigen::Vector3f> original = std::move(crop);
    std::vector<Eigen::Vector3f> current = original;

    Session<ScratchPool, Scratch> session(*pool_, *model_, o, K, box);
    const Setting& setting = session.setting;
    Work& work = session.work();

    std::vector<std::vector<IhfHypothesis>> tops;
    std::vector<IhfHypothesis> pool_extras;                         // further rotation modes of every iteration
    const bool hold_back = o.iterate_below > 0 && o.iterations > 0; // (refine() decides)
    runIterations(setting, work, original, current, 0, hold_back ? 0 : o.iterations, tops, pool_extras, res);
    std::vector<IhfHypothesis> seeded;
    if (o.depth_seeds > 0 && !(o.seed_below > 0)) { // (held back: refine() decides)
      const auto t_seeds = Clock::now();
      seeded = voteFromDepthSeeds(setting, work, original, median_depth);
      res.seconds_seeds = secondsSince(t_seeds);
    }
    chooseOutput(o, tops, seeded, pool_extras, res);
    res.kept = keptMask(current, box);
    res.ok = true;
  }
  catch (const std::exception& e) {
    res.ok = false;
    res.stop = IhfStop::Failed;
    res.error = e.what();
  }
  res.seconds = secondsSince(t_start);
  return res;
}

std::vector<PoolMember> IhfEstimator::refine(const DepthImage& depth, const Intrinsics& K, const Box& box_in,
                                             const SurfaceSamples& samples, double diameter,
                                             const PoolOptions& pool_options, IhfResult& res,
                                             const PointsView* organized) const
{
  if (!res.ok || res.pool.empty())
    return {};
  std::vector<PoolMember> members;
  auto refineAgain = [&] { // (members stay as they were if it throws)
    std::vector<Pose> candidates;
    for (const auto& h : res.pool)
      candidates.push_back(h.pose);
    std::vector<PoolMember> fresh = refinePool(samples, diameter, depth, K, box_in, candidates, pool_options, &members);
    members.swap(fresh);
  };
  auto scoresBelow = [&](double threshold) { return members.empty() || members.front().score.score < threshold; };
  refineAgain();
  const IhfOptions& o = options_;
  // A held-back result as estimate() leaves it: iteration 0 alone, its pool whole.
  const bool resumable =
      res.stop == IhfStop::HeldBack && res.iterations.size() == 1 && res.top.size() + res.seeded <= res.pool.size();
  const bool iterate = resumable && scoresBelow(o.iterate_below);
  const bool seeds_held_back = o.depth_seeds > 0 && o.seed_below > 0 && !(res.seconds_seeds > 0); // (once per result)
  if (iterate || (seeds_held_back && scoresBelow(o.seed_below)))
    resumeHeldBack(depth, K, box_in, organized, iterate, seeds_held_back, res, scoresBelow, refineAgain);
  // The last resorts of a pool that still fits badly: its best members' rotations where
  // the box says the object is, then its best members tilted.
  addBoxFittedMembers(samples, diameter, depth, K, box_in, pool_options, members);
  addTiltedMembers(samples, diameter, depth, K, box_in, pool_options, members);
  return members;
}

void IhfEstimator::resumeHeldBack(const DepthImage& depth, const Intrinsics& K, const Box& box_in,
                                  const PointsView* organized, bool iterate, bool seeds_held_back, IhfResult& res,
                                  const std::function<bool(double)>& scoresBelow,
                                  const std::function<void()>& refineAgain) const
{
  const IhfOptions& o = options_;
  try {
    const auto t_resumed = Clock::now();
    Box box; // the crop as estimate() took it: from the same points when it was given them
    const std::vector<Eigen::Vector3f> crop =
        organized ? organizedCrop(*organized, K, box_in, box) : depthCrop(depth, K, box_in, box);
    const double median_depth = checkCrop(crop, model_->info.diameter);
    Session<ScratchPool, Scratch> session(*pool_, *model_, o, K, box);
    const Setting& setting = session.setting;
    Work& work = session.work();
    if (iterate) {
      // Iterations 1..k from iteration 0's state, then the pool estimate() would give.
      IhfResult next = res;
      std::vector<std::vector<IhfHypothesis>> tops = {res.top};
      const auto first_extra = res.pool.begin() + std::ptrdiff_t(res.top.size() + res.seeded);
      const std::vector<IhfHypothesis> seeded(res.pool.begin() + std::ptrdiff_t(res.top.size()), first_extra);
      std::vector<IhfHypothesis> pool_extras(first_extra, res.pool.end());
      std::vector<Eigen::Vector3f> current = crop;
      runIterations(setting, work, crop, current, 1, o.iterations, tops, pool_extras, next);
      chooseOutput(o, tops, seeded, pool_extras, next);
      next.kept = keptMask(current, box);
      next.seconds += secondsSince(t_resumed);
      res = std::move(next);
      refineAgain();
    }
    if (seeds_held_back && scoresBelow(o.seed_below)) {
      const auto t_seeds = Clock::now();
      const std::vector<IhfHypothesis> seeded = voteFromDepthSeeds(setting, work, crop, median_depth);
      // Where estimate() puts them: right after the output iteration's top.
      res.pool.insert(res.pool.begin() + std::ptrdiff_t(std::min(res.top.size(), res.pool.size())), seeded.begin(),
                      seeded.end());
      res.seeded = seeded.size();
      res.seconds_seeds = secondsSince(t_seeds);
      res.seconds += res.seconds_seeds;
      if (!seeded.empty())
        refineAgain();
    }
  }
  catch (const std::exception&) {
    // A crop estimate() took does not fail here; an error in the later iterations (which
    // estimate() would report) keeps iteration 0's result and pool.
  }
}

} // namespace hocp
