#include <hocp/detection/detector.h>
#include <hocp/render/cloud_renderer.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace hocp {

namespace {
using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
} // namespace

/** What the detector keeps of an object: the estimator over its forest, the surface
 *  samples the refinement and the score use, and its calibration. */
struct Detector::Object {
  int obj_id = 0;
  std::shared_ptr<const IhfModel> forest;
  std::unique_ptr<IhfEstimator> estimator;
  SurfaceSamples samples;
  ScoreCalibration calibration;
  double diameter = 0;
};

IhfOptions DetectorOptions::defaultInference()
{
  IhfOptions o;
  o.iterations = 0;
  return o;
}

Detector::Detector(const DetectorOptions& options) : options_(options)
{
  options_.ihf.validate();
  refuseHeldBackIterations(options_.ihf, "the detector"); // (it refines its own pool)
  if (!(options_.min_box_ratio > 0 && options_.max_box_ratio >= options_.min_box_ratio))
    throw Error("detector: min_box_ratio must be > 0 and at most max_box_ratio");
  if (!(options_.suppression_overlap >= 0 && options_.suppression_overlap <= 1))
    throw Error("detector: suppression_overlap must be in [0, 1]");
  if (options_.explain_rounds < 0)
    throw Error("detector: explain_rounds must be >= 0");
  if (!(options_.explain_tolerance > 0))
    throw Error("detector: explain_tolerance must be > 0");
}

void Detector::addObject(int obj_id, std::shared_ptr<const IhfModel> forest, const ScoreCalibration& calibration)
{
  if (!forest)
    throw Error("detector: the forest of object " + std::to_string(obj_id) + " is null");
  if (forest->fromCloud() || forest->mesh.triangles.empty())
    throw Error("detector: the forest of object " + std::to_string(obj_id) + " (" + forest->info.name +
                ") was trained from a point cloud; detection refines on the mesh's surface and needs a mesh forest");
  auto o = std::make_shared<Object>();
  o->obj_id = obj_id;
  o->forest = forest;
  o->estimator = std::make_unique<IhfEstimator>(forest, options_.ihf);
  o->samples = *refinementSamples(*forest); // a mesh forest (checked above): never null
  o->calibration = calibration;
  o->diameter = forest->info.diameter;
  objects_.push_back(std::move(o));
}

namespace {

/** The pixels `pose` explains: where the object renders and the scene agrees with it. */
void explainPixels(const ObjectRenderer& renderer, const DepthImage& depth, double tolerance, DetectedInstance& d)
{
  DepthImage rendered;
  renderer.render(d.pose, rendered);
  d.explained = Image<std::uint8_t>(depth.width, depth.height, 0);
  d.explained_pixels = 0;
  int x0 = depth.width, y0 = depth.height, x1 = -1, y1 = -1;
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x) {
      const float r = rendered(x, y), z = depth(x, y);
      if (!(r > 0) || !(z > 0) || !std::isfinite(z) || std::abs(double(z) - r) > tolerance)
        continue;
      d.explained(x, y) = 1;
      ++d.explained_pixels;
      x0 = std::min(x0, x);
      y0 = std::min(y0, y);
      x1 = std::max(x1, x);
      y1 = std::max(y1, y);
    }
  d.explained_box = x1 >= 0 ? Box{x0, y0, x1 - x0 + 1, y1 - y0 + 1} : Box{};
}

/** The order of instances and candidates: best confidence first (stable: ties keep their order). */
bool moreConfident(const DetectedInstance& a, const DetectedInstance& b) { return a.confidence > b.confidence; }

/** `depth` with the removed planes' pixels marked -1: no evidence either way. */
DepthImage withoutPlanes(const DepthImage& depth, const Regions& regions)
{
  DepthImage out = depth;
  for (std::size_t i = 0; i < out.data.size() && i < regions.labels.data.size(); ++i)
    if (regions.labels.data[i] == Regions::kPlane)
      out.data[i] = -1;
  return out;
}

/** What the forest is given: the marked pixels (< 0) without depth. */
DepthImage forestInput(const DepthImage& marked)
{
  DepthImage out = marked;
  for (float& z : out.data)
    z = std::max(z, 0.0f);
  return out;
}

/** Unless the `taken` pixels cover more than `overlap` of what d explains: takes those
 *  pixels and returns true. */
bool takePixels(const DetectedInstance& d, double overlap, Image<std::uint8_t>& taken)
{
  int covered = 0;
  for (std::size_t i = 0; i < taken.data.size(); ++i)
    covered += d.explained.data[i] && taken.data[i] ? 1 : 0;
  if (covered > overlap * d.explained_pixels)
    return false;
  for (std::size_t i = 0; i < taken.data.size(); ++i)
    taken.data[i] |= d.explained.data[i];
  return true;
}

/** The pixels of `region` that still have depth in `search`, as a proposal (none when fewer
 *  than min_region_pixels are left). */
std::optional<Proposal> remainingProposal(const Regions& regions, int region, const DepthImage& search,
                                          const ProposalOptions& o)
{
  const Box& rb = regions.boxes[std::size_t(region - 1)];
  int x0 = search.width, y0 = search.height, x1 = -1, y1 = -1, pixels = 0;
  for (int y = rb.y; y < rb.y + rb.height; ++y)
    for (int x = rb.x; x < rb.x + rb.width; ++x)
      if (regions.labels(x, y) == region && search(x, y) > 0) {
        ++pixels;
        x0 = std::min(x0, x);
        y0 = std::min(y0, y);
        x1 = std::max(x1, x);
        y1 = std::max(y1, y);
      }
  if (pixels < o.min_region_pixels)
    return std::nullopt;
  Proposal p;
  p.region = region;
  p.pixels = pixels;
  p.depth = regions.depths[std::size_t(region - 1)];
  const double w = x1 - x0 + 1, h = y1 - y0 + 1, mx = o.box_margin * w, my = o.box_margin * h;
  p.box =
      Box{int(std::floor(x0 - mx)), int(std::floor(y0 - my)), int(std::ceil(w + 2 * mx)), int(std::ceil(h + 2 * my))}
          .clipped(search.width, search.height);
  p.window_for = -1;
  p.remainder = true;
  return p;
}

} // namespace

bool Detector::tries(const Object& obj, std::size_t k, const Proposal& p, const Regions& regions,
                     const Intrinsics& K) const
{
  if (p.window_for >= 0)
    return p.window_for == int(k); // a window is sized for one object
  if (!(p.depth > 0))
    return false;
  const double side = K.fx * obj.diameter / p.depth;
  const Box& rb = regions.boxes[std::size_t(p.region - 1)];
  const double extent = std::max(rb.width, rb.height);
  return extent >= options_.min_box_ratio * side && extent <= options_.max_box_ratio * side;
}

std::optional<DetectedInstance> Detector::registerProposal(std::size_t k, const DepthImage& forest_input,
                                                           const DepthImage& search, const DepthImage& depth,
                                                           const Intrinsics& K, const Box& box,
                                                           DetectionResult& timing) const
{
  const Object& obj = *objects_[k];
  const IhfResult r = obj.estimator->estimate(forest_input, K, box);
  timing.seconds_forest += r.seconds;
  if (!r.ok)
    return std::nullopt;
  std::vector<Pose> poses;
  for (const auto& h : r.pool)
    poses.push_back(h.pose);
  const auto t_refine = Clock::now();
  const std::vector<PoolMember> members = refinePool(obj.samples, obj.diameter, search, K, box, poses, options_.pool);
  timing.seconds_refine += secondsSince(t_refine);
  if (members.empty())
    return std::nullopt;
  DetectedInstance d;
  d.object = int(k);
  d.obj_id = obj.obj_id;
  d.name = obj.forest->info.name;
  d.pose = members.front().pose;
  // Scored over the whole image and its full depth: a window's box cuts the object, and
  // what an accepted instance explains in front of this one is an occluder, not a conflict.
  const Box whole{0, 0, K.width, K.height};
  d.score = scoreOcclusionAware(obj.samples, obj.diameter, depth, K, whole, d.pose, options_.pool.score).score;
  d.confidence = obj.calibration.probability(d.score);
  d.calibrated = obj.calibration.fitted;
  return d;
}

void Detector::suppress(std::vector<DetectedInstance>& candidates, std::size_t first, const DepthImage& depth,
                        const Intrinsics& K, Image<std::uint8_t>& taken, std::vector<DetectedInstance>& instances) const
{
  std::stable_sort(candidates.begin() + std::ptrdiff_t(first), candidates.end(), moreConfident);
  for (std::size_t c = first; c < candidates.size(); ++c) {
    DetectedInstance& d = candidates[c];
    if (d.confidence < options_.min_confidence)
      break;
    const Object& obj = *objects_[std::size_t(d.object)];
    explainPixels(*obj.forest->renderer(K), depth, options_.explain_tolerance * obj.diameter, d);
    if (d.explained_pixels >= options_.min_explained_pixels && takePixels(d, options_.suppression_overlap, taken))
      instances.push_back(d);
  }
}

DetectionResult Detector::detect(const DepthImage& depth, const Intrinsics& K) const
{
  DetectionResult out;
  const auto t0 = Clock::now();
  if (K.width <= 0 || K.height <= 0 || depth.width != K.width || depth.height != K.height || depth.empty())
    return out;

  // 1. Proposals, with windows of every object's size over large regions.
  std::vector<double> diameters;
  for (const auto& o : objects_)
    diameters.push_back(o->diameter);
  out.regions = segmentRegions(depth, K, options_.proposals);
  out.proposals = proposeBoxes(out.regions, K, diameters, options_.proposals);
  out.seconds_proposals = secondsSince(t0);

  // 2. Each proposal registered by the objects it fits; 3. one answer per instance. Then
  // the pixels the instances explain are taken out and what is left of their regions is
  // registered again (objects that touch, where the windows found one of them twice).
  // The planes' pixels are no evidence from here on (depth -1, scoreOcclusionAware()'s
  // "neither way"): a pose that sinks into the table finds no support there, and an
  // object's foot beside it no conflict. The forest sees no depth there: no votes on it.
  const DepthImage scene = withoutPlanes(depth, out.regions);
  Image<std::uint8_t> taken(K.width, K.height, 0);
  DepthImage search = scene;
  std::size_t first_proposal = 0;
  for (int round = 0; round <= options_.explain_rounds; ++round) {
    const auto t1 = Clock::now();
    const std::size_t first_candidate = out.candidates.size();
    const DepthImage forest_input = forestInput(search);
    for (std::size_t p = first_proposal; p < out.proposals.size(); ++p)
      for (std::size_t k = 0; k < objects_.size(); ++k) {
        if (!tries(*objects_[k], k, out.proposals[p], out.regions, K))
          continue;
        ++out.registrations;
        if (auto d = registerProposal(k, forest_input, search, scene, K, out.proposals[p].box, out)) {
          d->proposal = int(p);
          d->round = round;
          out.candidates.push_back(std::move(*d));
        }
      }
    const auto t2 = Clock::now();
    out.seconds_registration += std::chrono::duration<double>(t2 - t1).count();
    const std::size_t instances_before = out.instances.size();
    suppress(out.candidates, first_candidate, scene, K, taken, out.instances);
    out.seconds_suppression += secondsSince(t2);
    if (out.instances.size() == instances_before || round == options_.explain_rounds)
      break;
    // What the instances of this round leave of their regions becomes new proposals.
    for (std::size_t i = 0; i < taken.data.size(); ++i)
      if (taken.data[i])
        search.data[i] = -1;
    first_proposal = out.proposals.size();
    for (std::size_t i = instances_before; i < out.instances.size(); ++i) {
      const int region = out.proposals[std::size_t(out.instances[i].proposal)].region;
      if (std::any_of(out.proposals.begin() + std::ptrdiff_t(first_proposal), out.proposals.end(),
                      [&](const Proposal& p) { return p.region == region; }))
        continue; // another instance of this round already left it
      if (auto rest = remainingProposal(out.regions, region, search, options_.proposals))
        out.proposals.push_back(*rest);
    }
    if (first_proposal == out.proposals.size())
      break;
  }
  std::stable_sort(out.candidates.begin(), out.candidates.end(), moreConfident);
  // The later rounds can find, beside an instance accepted earlier, a better one that
  // explains many of the same pixels (a wrong object's pose on part of an object that
  // touched another, then that object): the instances suppress each other once more,
  // best confidence first.
  const auto t3 = Clock::now();
  std::vector<DetectedInstance> found = std::move(out.instances);
  out.instances.clear();
  std::fill(taken.data.begin(), taken.data.end(), std::uint8_t(0));
  std::stable_sort(found.begin(), found.end(), moreConfident);
  for (auto& d : found)
    if (takePixels(d, options_.suppression_overlap, taken))
      out.instances.push_back(std::move(d));
  out.seconds_suppression += secondsSince(t3);
  out.seconds = secondsSince(t0);
  return out;
}

} // namespace hocp
