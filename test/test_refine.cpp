// The refine module (doc/refine.md): projective point-to-plane ICP recovers known
// perturbations on rendered scenes within its measured basin, with and without an
// occluder; the occlusion-aware score ranks the right pose above the wrong ones a method
// meets (a 180-degree turn, a pose sunk into the table, a pose on a distractor, a box on
// the empty table); and the pool is deterministic from parallel threads.
#include <hocp/eval/metrics.h>
#include <hocp/eval/refine.h>
#include <hocp/refine/hypothesis_pool.h>
#include <hocp/render/synthetic.h>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <thread>

using namespace hocp;

namespace {

struct Scene {
  std::unique_ptr<ClutteredScene> scene;
  eval::ObjectModel model;
  SurfaceSamples samples;
  eval::ModelPoints eval_points;
  Box box;
};

std::unique_ptr<Scene> makeScene(bool occluder, std::uint64_t seed = 3, int distractors = 0)
{
  auto s = std::make_unique<Scene>();
  const Mesh mesh = makeDemoObject();
  ClutteredSceneOptions o;
  o.seed = seed;
  o.distractors = distractors;
  o.occluder = occluder;
  s->scene = makeClutteredScene(mesh, o);
  s->model = eval::makeObjectModel(1, mesh, mesh.diameter(), false, 4000, 1);
  s->samples = eval::surfaceSamples(s->model);
  s->eval_points = eval::ModelPoints(mesh.vertices);
  const Box& b = s->scene->object_box;
  s->box = Box{b.x - b.width / 10, b.y - b.height / 10, b.width + b.width / 5, b.height + b.height / 5};
  return s;
}

/** The truth moved by `deg` degrees about a random axis and `frac` diameters in a random direction. */
Pose perturbed(const Pose& truth, double deg, double frac, double diameter, std::mt19937& rng)
{
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  Pose p = truth;
  // Turned about the object's centre, so that the rotation does not also move it.
  const Eigen::Vector3d c = truth.translation();
  p.linear() = Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix() * truth.linear();
  p.translation() = c + frac * diameter * dir;
  return p;
}

double errorDiam(const Scene& s, const Pose& p)
{
  return s.eval_points.add(s.scene->object_pose, p) / s.model.diameter;
}

/** The fraction of `n` starts `deg` degrees and `frac` diameters off that end within 0.05 d. */
double recovered(const Scene& s, double deg, double frac, int n, double* worst = nullptr)
{
  std::mt19937 rng(7);
  int ok = 0;
  double w = 0;
  for (int i = 0; i < n; ++i) {
    const Pose start = perturbed(s.scene->object_pose, deg, frac, s.model.diameter, rng);
    const ProjectiveIcpResult r =
        refineProjective(s.samples, s.model.diameter, s.scene->depth, s.scene->K, s.box, start);
    const double e = errorDiam(s, r.pose);
    ok += e < 0.05;
    w = std::max(w, e);
  }
  if (worst)
    *worst = w;
  return double(ok) / n;
}

} // namespace

TEST(ProjectiveIcp, RecoversKnownPerturbations)
{
  for (bool occluder : {false, true}) {
    const auto s = makeScene(occluder);
    double worst = 0;
    const double small = recovered(*s, 5, 0.03, 20, &worst);
    std::printf("[ basin  ] %s: 5 deg, 0.03 d: %.2f recovered (worst %.3f d)\n", occluder ? "occluded" : "clear", small,
                worst);
    for (double deg : {10.0, 15.0, 25.0})
      for (double frac : {0.05, 0.1, 0.2})
        std::printf("[ basin  ] %s: %.0f deg, %.2f d: %.2f recovered\n", occluder ? "occluded" : "clear", deg, frac,
                    recovered(*s, deg, frac, 20));
    EXPECT_EQ(small, 1.0);
    // The basin measured here (doc/refine.md): most starts 15 degrees and 0.1 d off end right.
    EXPECT_GE(recovered(*s, 10, 0.05, 20), 0.9);
    EXPECT_GE(recovered(*s, 15, 0.10, 20), 0.8);
  }
}

namespace {

Pose turnedAbout(const Pose& pose, int axis, const SurfaceSamples& samples)
{
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : samples.points)
    c += p.cast<double>();
  c /= double(samples.points.size());
  Pose turn = Pose::Identity();
  turn.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
  turn.translation() = c - turn.linear() * c;
  return pose * turn;
}

double scoreOf(const Scene& s, const Pose& pose, const SurfaceSamples* samples = nullptr)
{
  return scoreOcclusionAware(samples ? *samples : s.samples, s.model.diameter, s.scene->depth, s.scene->K, s.box, pose)
      .score;
}

/** `pose` refined on the scene, as a method's output would be. */
Pose refined(const Scene& s, const Pose& pose, const SurfaceSamples* samples = nullptr, const Box* box = nullptr)
{
  return refineProjective(samples ? *samples : s.samples, s.model.diameter, s.scene->depth, s.scene->K,
                          box ? *box : s.box, pose)
      .pose;
}

} // namespace

// The wrong poses a method meets, each against the right one: the turns, a pose sunk into
// the table (the table hides the rest: occluded, not a conflict, but little of it is seen),
// the object refined onto a distractor, the object standing on the empty table, and another
// object's model at the object. Each scores below every right pose of these scenes.
TEST(OcclusionScore, RanksTheRightPoseAboveTheWrongOnesAMethodMeets)
{
  const auto clear = makeScene(false, 3, 3), occluded = makeScene(true, 3, 3);
  const double right_clear = scoreOf(*clear, clear->scene->object_pose);
  const double right_occluded = scoreOf(*occluded, occluded->scene->object_pose);
  const auto sc = scoreOcclusionAware(occluded->samples, occluded->model.diameter, occluded->scene->depth,
                                      occluded->scene->K, occluded->box, occluded->scene->object_pose);
  std::printf("[ score  ] right pose: %.3f clear, %.3f behind the occluder (%d inliers, %d occluded, %d conflicts "
              "of %d visible)\n",
              right_clear, right_occluded, sc.inliers, sc.occluded, sc.conflicts, sc.visible);
  EXPECT_GT(sc.occluded, sc.visible / 10) << "the occluder hides part of the object";
  const double right = std::min(right_clear, right_occluded);
  EXPECT_GT(right, 0.6);

  for (const Scene* s : {clear.get(), occluded.get()}) {
    const Pose& truth = s->scene->object_pose;
    const double mine = scoreOf(*s, truth);
    const char* which = s == clear.get() ? "clear" : "occluded";
    for (int axis = 0; axis < 3; ++axis) {
      const Pose turned = turnedAbout(truth, axis, s->samples);
      const double t = scoreOf(*s, turned), tr = scoreOf(*s, refined(*s, turned));
      std::printf("[ score  ] %s: turned about %c: %.3f, refined %.3f\n", which, "xyz"[axis], t, tr);
      EXPECT_LT(t, mine);
      if (errorDiam(*s, refined(*s, turned)) > 0.1) { // (a refinement back to the right pose scores as it)
        EXPECT_LT(tr, right);
      }
    }
    // Sunk into the table by 0.3 d along the table's normal (the model's z is up).
    Pose sunk = truth;
    sunk.translation() -= 0.3 * s->model.diameter * (truth.linear() * Eigen::Vector3d::UnitZ());
    std::printf("[ score  ] %s: sunk 0.3 d into the table: %.3f\n", which, scoreOf(*s, sunk));
    EXPECT_LT(scoreOf(*s, sunk), right);
    // Started on each distractor (the object's rotation, centred on it) and refined in the
    // object's box, as a method whose votes went to the distractor would end.
    for (std::size_t k = 2; k < s->scene->items.size(); ++k) {
      const RenderItem& d = s->scene->items[k];
      if (d.mesh->name != "distractor")
        continue;
      Pose on = truth;
      on.translation() = d.pose * d.mesh->bounds().center().cast<double>();
      const Pose fit = refined(*s, on);
      if (errorDiam(*s, fit) < 0.1)
        continue; // the refinement left the distractor for the object
      std::printf("[ score  ] %s: started on distractor %zu: %.3f\n", which, k, scoreOf(*s, fit));
      EXPECT_LT(scoreOf(*s, fit), right);
    }
  }

  // The object standing on the empty table, 0.3 m from where it is.
  {
    const Scene& s = *clear;
    const Eigen::Vector3d up = s.scene->object_pose.linear() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d side = up.cross(Eigen::Vector3d::UnitZ()).normalized();
    Pose empty = s.scene->object_pose;
    empty.translation() += 0.3 * side;
    const Eigen::Vector2d uv = s.scene->K.project(empty.translation());
    const Box box{int(uv.x()) - s.box.width / 2, int(uv.y()) - s.box.height / 2, s.box.width, s.box.height};
    const Pose fit = refined(s, empty, nullptr, &box);
    const double score = scoreOcclusionAware(s.samples, s.model.diameter, s.scene->depth, s.scene->K, box, fit).score;
    std::printf("[ score  ] a box on the empty table: %.3f\n", score);
    EXPECT_LT(score, right);
  }
  // Another object's model (a cylinder the object's size) at the object, refined.
  {
    const Scene& s = *occluded;
    const eval::ObjectModel other_model =
        eval::makeObjectModel(2, makeCylinder(0.04f, 0.12f), s.model.diameter, false, 4000, 1);
    const SurfaceSamples other = eval::surfaceSamples(other_model);
    const Pose fit = refined(s, s.scene->object_pose, &other);
    std::printf("[ score  ] another object's model: %.3f\n", scoreOf(s, fit, &other));
    EXPECT_LT(scoreOf(s, fit, &other), right);
  }
}

// The pool gives the same members, poses and scores from parallel threads as alone, and the
// right pose wins among a turn and a far start.
TEST(HypothesisPool, DeterministicAndTheRightPoseWins)
{
  const auto s = makeScene(true, 3, 3);
  std::mt19937 rng(11);
  const Pose truth = s->scene->object_pose;
  const std::vector<Pose> candidates = {perturbed(truth, 8, 0.04, s->model.diameter, rng),
                                        turnedAbout(truth, 2, s->samples),
                                        perturbed(truth, 60, 0.5, s->model.diameter, rng)};
  auto run = [&] {
    return refinePool(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, candidates);
  };
  const std::vector<PoolMember> alone = run();
  ASSERT_FALSE(alone.empty());
  EXPECT_LT(errorDiam(*s, alone.front().pose), 0.05);
  for (std::size_t i = 1; i < alone.size(); ++i)
    EXPECT_GE(alone[i - 1].score.score, alone[i].score.score);
  std::vector<std::vector<PoolMember>> parallel(4);
  std::vector<std::thread> threads;
  for (auto& p : parallel)
    threads.emplace_back([&p, &run] { p = run(); });
  for (auto& t : threads)
    t.join();
  for (const auto& p : parallel) {
    ASSERT_EQ(p.size(), alone.size());
    for (std::size_t i = 0; i < p.size(); ++i) {
      EXPECT_TRUE(p[i].pose.matrix() == alone[i].pose.matrix());
      EXPECT_EQ(p[i].score.score, alone[i].score.score);
    }
  }
}

// Members refined by an earlier call are reused by start pose: the pool of the same
// candidates, reordered and extended, is member for member the one computed afresh.
TEST(HypothesisPool, MembersRefinedBeforeAreReusedExactly)
{
  const auto s = makeScene(true, 3, 3);
  std::mt19937 rng(12);
  const Pose truth = s->scene->object_pose;
  const std::vector<Pose> first = {perturbed(truth, 40, 0.3, s->model.diameter, rng),
                                   perturbed(truth, 8, 0.04, s->model.diameter, rng)};
  std::vector<Pose> second = {first[1], perturbed(truth, 60, 0.5, s->model.diameter, rng), first[0]};
  const auto pool = [&](const std::vector<Pose>& c, const std::vector<PoolMember>* before) {
    return refinePool(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, c, {}, before);
  };
  const std::vector<PoolMember> before = pool(first, nullptr);
  const std::vector<PoolMember> fresh = pool(second, nullptr), reused = pool(second, &before);
  ASSERT_EQ(reused.size(), fresh.size());
  for (std::size_t i = 0; i < fresh.size(); ++i) {
    EXPECT_TRUE(reused[i].start.matrix() == fresh[i].start.matrix()) << i;
    EXPECT_TRUE(reused[i].pose.matrix() == fresh[i].pose.matrix()) << i;
    EXPECT_EQ(reused[i].score.score, fresh[i].score.score) << i;
    EXPECT_EQ(reused[i].icp.iterations, fresh[i].icp.iterations) << i;
    EXPECT_EQ(reused[i].source, fresh[i].source) << i;
    EXPECT_EQ(reused[i].turned, fresh[i].turned) << i;
  }
  // A start no earlier member had is refined: a member that only looks like one is not taken.
  std::vector<PoolMember> decoy = before;
  for (auto& m : decoy) {
    m.pose = m.icp.pose = Pose::Identity();
    m.start.translation().x() += 1e-9;
  }
  const std::vector<PoolMember> unfooled = pool(second, &decoy);
  ASSERT_EQ(unfooled.size(), fresh.size());
  for (std::size_t i = 0; i < fresh.size(); ++i)
    EXPECT_TRUE(unfooled[i].pose.matrix() == fresh[i].pose.matrix()) << i;
}

// Bad input never throws: no samples, a depth image of another size, a non-finite start.
TEST(ProjectiveIcp, BadInputReturnsTheStartUnconverged)
{
  const auto s = makeScene(false);
  const Pose truth = s->scene->object_pose;
  const ProjectiveIcpResult none =
      refineProjective(SurfaceSamples{}, s->model.diameter, s->scene->depth, s->scene->K, s->box, truth);
  EXPECT_FALSE(none.converged);
  EXPECT_TRUE(none.pose.matrix() == truth.matrix());
  const ProjectiveIcpResult small =
      refineProjective(s->samples, s->model.diameter, DepthImage(10, 10, 0.8f), s->scene->K, s->box, truth);
  EXPECT_FALSE(small.converged);
  Pose nan = truth;
  nan.translation().x() = std::numeric_limits<double>::quiet_NaN();
  const ProjectiveIcpResult bad =
      refineProjective(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, nan);
  EXPECT_FALSE(bad.converged);
  EXPECT_EQ(scoreOcclusionAware(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, nan).score, 0.0);
  EXPECT_TRUE(refinePool(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, {nan}).empty());
}

// A negative depth is evidence neither way (the detector marks removed planes and found
// instances so): the samples there count as occluded, not as conflicts, and the inlier
// fraction of the right pose stays what the rest of the object gives.
TEST(OcclusionScore, NegativeDepthIsNeitherSupportNorConflict)
{
  const auto s = makeScene(false, 3, 3);
  const Pose& truth = s->scene->object_pose;
  const auto before = scoreOcclusionAware(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, truth);
  DepthImage marked = s->scene->depth, missing = s->scene->depth;
  // The lower half of the box marked (-1) in one copy, without depth (0) in the other.
  for (int y = s->box.y + s->box.height / 2; y < s->box.y + s->box.height; ++y)
    for (int x = s->box.x; x < s->box.x + s->box.width; ++x)
      if (marked.inside(x, y)) {
        marked(x, y) = -1;
        missing(x, y) = 0;
      }
  const auto m = scoreOcclusionAware(s->samples, s->model.diameter, marked, s->scene->K, s->box, truth);
  const auto z = scoreOcclusionAware(s->samples, s->model.diameter, missing, s->scene->K, s->box, truth);
  EXPECT_EQ(m.visible, before.visible);
  EXPECT_GT(m.occluded, before.occluded + before.visible / 5);
  EXPECT_LE(m.conflicts, before.conflicts);
  EXPECT_NEAR(m.inlier_fraction, before.inlier_fraction, 0.1);
  EXPECT_GT(z.conflicts, before.conflicts + before.visible / 5); // no depth where the model is seen: conflicts
  EXPECT_GT(m.score, z.score);
}

// With OcclusionScoreOptions::box_margin, the box is the object's whole projection plus the
// margin: box_fit is the overlap of the posed model's projected bounds with it. Known
// answers: the right pose fills it; the pose brought to 1/s of its distance projects s times
// larger about nearly the same centre (IoU 1 / s^2); moved sideways by half the box's core
// width, IoU 1 / 3. Off (the default), the score is what it was.
TEST(OcclusionScore, TheBoxExtentMeasuresHowThePoseFillsTheBox)
{
  const auto s = makeScene(true, 3, 3);
  const Pose& truth = s->scene->object_pose;
  OcclusionScoreOptions on;
  on.box_margin = 0.1; // makeScene()'s box: the silhouette's bounds plus a tenth on each side
  auto score = [&](const Pose& p, const OcclusionScoreOptions& o) {
    return scoreOcclusionAware(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, p, o);
  };
  const OcclusionScore off = score(truth, {}), right = score(truth, on);
  EXPECT_EQ(off.box_fit, 1.0);
  EXPECT_GT(right.box_fit, 0.85) << "the right pose fills the box's core (up to whole-pixel rounding)";
  EXPECT_NEAR(right.score, off.score * std::sqrt(right.box_fit), 1e-12);

  const double s_closer = 1.4;
  Pose closer = truth;
  closer.translation() /= s_closer;
  const double closer_fit = score(closer, on).box_fit;
  EXPECT_NEAR(closer_fit, right.box_fit / (s_closer * s_closer), 0.05);

  Pose aside = truth;
  const double core_width = s->box.width / 1.2;
  aside.translation().x() += 0.5 * core_width * truth.translation().z() / s->scene->K.fx;
  EXPECT_NEAR(score(aside, on).box_fit, right.box_fit / 3.0, 0.05);

  // The box clipped by the image's border (the principal point moved so that the object's
  // centre projects onto column 0): the right pose still fills what is left of it.
  Intrinsics K_edge = s->scene->K;
  const int shift = s->box.x + s->box.width / 2;
  K_edge.cx -= shift;
  const Box clipped = Box{s->box.x - shift, s->box.y, s->box.width, s->box.height}.clipped(K_edge.width, K_edge.height);
  ASSERT_EQ(clipped.x, 0);
  const double edge_fit =
      scoreOcclusionAware(s->samples, s->model.diameter, s->scene->depth, K_edge, clipped, truth, on).box_fit;
  EXPECT_GT(edge_fit, 0.8); // (the far side's inset is taken from the clipped width: too little)

  Pose behind = truth;
  behind.translation().z() = -1;
  EXPECT_EQ(score(behind, on).score, 0.0);
  std::printf("[ score  ] box fit: right %.3f (%.3f in a box the image's border clipped), at 1/%.1f of its "
              "distance %.3f, half a box aside %.3f\n",
              right.box_fit, edge_fit, s_closer, closer_fit, score(aside, on).box_fit);
}

// Starts 40 to 80 degrees off about the camera's x or y axis, many of them beyond the
// refinement's basin: in the clear scene the tilted starts of the pool's best member
// (addTiltedMembers()) bring the right pose back for about half of those (8 of 15 today), as a
// member marked tilted. In both scenes they never lower the best score, are deterministic,
// and a pool that fits well gets none.
TEST(HypothesisPool, TiltedStartsBringBackRotationsBeyondTheBasin)
{
  for (const bool occluder : {false, true}) {
    const auto s = makeScene(occluder, 3, 3);
    const Pose& truth = s->scene->object_pose;
    PoolOptions o;
    o.add_turns = false;
    auto tilts = [&](std::vector<PoolMember>& m) {
      return addTiltedMembers(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, o, m);
    };
    int wrong = 0, back = 0;
    for (const int deg : {40, 50, 60, 70, 80})
      for (const int axis : {0, 1})
        for (const double sign : {-1.0, 1.0}) {
          Pose start = truth;
          start.linear() = Eigen::AngleAxisd(sign * deg * M_PI / 180, Eigen::Vector3d::Unit(axis)) * truth.linear();
          std::vector<PoolMember> members =
              refinePool(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, {start}, o);
          ASSERT_EQ(members.size(), 1u);
          const std::vector<PoolMember> alone = members;
          const std::size_t added = tilts(members);
          EXPECT_GE(members.front().score.score, alone.front().score.score);
          EXPECT_EQ(added, alone.front().score.score < o.tilt_below ? 4u : 0u);
          if (errorDiam(*s, alone.front().pose) < 0.1)
            continue;
          ++wrong;
          if (errorDiam(*s, members.front().pose) < 0.05) {
            ++back;
            EXPECT_TRUE(members.front().tilted);
          }
          std::vector<PoolMember> again = alone; // deterministic
          tilts(again);
          ASSERT_EQ(again.size(), members.size());
          for (std::size_t i = 0; i < members.size(); ++i)
            EXPECT_TRUE(again[i].pose.matrix() == members[i].pose.matrix());
        }
    std::printf("[ tilts  ] %s: %d of 20 starts end wrong alone; the tilts bring %d of them back\n",
                occluder ? "occluded" : "clear", wrong, back);
    EXPECT_GE(wrong, 8);
    if (!occluder) { // (behind the occluder these starts drift off too far for a tilt: 0 of 16 came back)
      EXPECT_GE(3 * back, wrong);
    }
  }
}

// boxFittedPose(): with the right rotation the box alone gives the translation, occluder
// or not, and in a box clipped by the image's border: sideways to a fraction of the
// diameter, and the distance to the box's precision (one pixel in a box of a hundred is
// 1%). A box that says nothing of the distance gives none.
TEST(BoxFittedPose, TheRightRotationInTheBoxGivesTheTranslation)
{
  const auto s = makeScene(true, 3, 3);
  const Pose& truth = s->scene->object_pose;
  const Intrinsics& K = s->scene->K;
  const Eigen::Vector3d ray = truth.translation().normalized();
  auto along = [&](const std::optional<Pose>& p) { // distance error, fraction of the distance
    return p ? std::abs(ray.dot(p->translation() - truth.translation())) / truth.translation().norm() : HUGE_VAL;
  };
  auto sideways = [&](const std::optional<Pose>& p) { // error across the line of sight, diameters
    if (!p)
      return HUGE_VAL;
    const Eigen::Vector3d e = p->translation() - truth.translation();
    return (e - ray.dot(e) * ray).norm() / s->model.diameter;
  };
  // The box of the samples' own projection (whole pixels), grown by the margin.
  const Box exact = projectedBox(s->samples.points, truth, K, 0.1);
  const std::optional<Pose> own = boxFittedPose(s->samples, truth.linear(), K, exact, 0.1, K.width, K.height);
  ASSERT_TRUE(own.has_value());
  EXPECT_TRUE(own->linear() == truth.linear());
  EXPECT_LT(sideways(own), 0.01);
  EXPECT_LT(along(own), 0.015);
  // The scene's box: the rendered silhouette's bounds.
  const std::optional<Pose> fitted = boxFittedPose(s->samples, truth.linear(), K, s->box, 0.1, K.width, K.height);
  EXPECT_LT(sideways(fitted), 0.02);
  EXPECT_LT(along(fitted), 0.03);

  // Clipped on the left (the principal point moved so that the centre projects onto column 0).
  Intrinsics K_edge = K;
  const int shift = s->box.x + s->box.width / 2;
  K_edge.cx -= shift;
  const Box clipped = Box{s->box.x - shift, s->box.y, s->box.width, s->box.height}.clipped(K.width, K.height);
  ASSERT_EQ(clipped.x, 0);
  const std::optional<Pose> edge = boxFittedPose(s->samples, truth.linear(), K_edge, clipped, 0.1, K.width, K.height);
  EXPECT_LT(sideways(edge), 0.08); // (the free side's margin is taken from the clipped width: too little)
  EXPECT_LT(along(edge), 0.03);

  // The whole image: every side on the border, no size to read the distance from.
  EXPECT_FALSE(boxFittedPose(s->samples, truth.linear(), K, Box{0, 0, K.width, K.height}, 0.1, K.width, K.height));
  EXPECT_FALSE(boxFittedPose(s->samples, truth.linear(), K, s->box, -1, K.width, K.height));
  EXPECT_FALSE(boxFittedPose(s->samples, truth.linear(), K, Box{}, 0.1, K.width, K.height));
  EXPECT_FALSE(boxFittedPose(s->samples, truth.linear(), K, Box{K.width + 5, 10, 40, 40}, 0.1, K.width, K.height));
  EXPECT_FALSE(boxFittedPose(s->samples, Eigen::Matrix3d::Constant(NAN), K, s->box, 0.1, K.width, K.height));
  EXPECT_FALSE(boxFittedPose(SurfaceSamples{}, truth.linear(), K, s->box, 0.1, K.width, K.height));
  std::printf("[ box    ] translation from the box: %.3f d sideways, distance %.1f%% off (the samples' own box: "
              "%.3f d, %.1f%%; clipped on one side: %.3f d, %.1f%%)\n",
              sideways(fitted), 100 * along(fitted), sideways(own), 100 * along(own), sideways(edge),
              100 * along(edge));
}

// A start on the occluder in front of the object (where the forest's centre votes land when
// an occluder hides most of it) with a rotation near the right one, or near a 180-degree
// turn of it: alone it stays wrong; addBoxFittedMembers() starts its rotation and the
// rotation's three turns where the box says the object is, and the refined pose is right.
// Off (no margin, or box_below 0) it adds nothing.
TEST(HypothesisPool, BoxFittedStartsBringBackAPoseOnTheOccluder)
{
  const auto s = makeScene(true, 3, 3);
  const Pose& truth = s->scene->object_pose;
  PoolOptions o;
  o.add_turns = false;
  o.score.box_margin = 0.1;
  std::mt19937 rng(11);
  int wrong = 0, back = 0;
  for (int i = 0; i < 8; ++i) {
    Pose start = perturbed(truth, 8, 0.05, s->model.diameter, rng);
    if (i >= 4) // turned about a model axis
      start.linear() = start.linear() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::Unit(i % 3)).toRotationMatrix();
    start.translation() *= 1.0 - 1.5 * s->model.diameter / truth.translation().norm(); // 1.5 d nearer
    std::vector<PoolMember> members =
        refinePool(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, {start}, o);
    if (errorDiam(*s, members.front().pose) < 0.1)
      continue;
    ++wrong;
    const std::vector<PoolMember> alone = members;
    ASSERT_LT(alone.front().score.score, o.box_below);
    EXPECT_EQ(addBoxFittedMembers(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, o, members), 4u);
    // Unturned, the start of the member's own rotation lies on the object's visible surface:
    // the box gave its distance to about 1%, the scene's depth the rest.
    const auto own = std::find_if(members.begin(), members.end(), [&](const PoolMember& m) {
      return m.box_fitted && m.start.linear() == alone.front().pose.linear();
    });
    ASSERT_NE(own, members.end());
    if (i < 4) {
      EXPECT_LT((own->start.translation() - truth.translation()).norm(), 0.05 * s->model.diameter);
    }
    if (errorDiam(*s, members.front().pose) < 0.1) {
      ++back;
      EXPECT_TRUE(members.front().box_fitted);
    }
    std::vector<PoolMember> again = alone; // deterministic
    addBoxFittedMembers(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, o, again);
    ASSERT_EQ(again.size(), members.size());
    for (std::size_t k = 0; k < members.size(); ++k)
      EXPECT_TRUE(again[k].pose.matrix() == members[k].pose.matrix());
    for (const double margin : {-1.0, 0.1}) { // off
      PoolOptions off = o;
      off.score.box_margin = margin;
      off.box_below = margin < 0 ? o.box_below : 0;
      std::vector<PoolMember> unchanged = alone;
      EXPECT_EQ(
          addBoxFittedMembers(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, off, unchanged), 0u);
    }
  }
  // Bad input adds nothing and never throws: no diameter, a box off the image.
  std::vector<PoolMember> members =
      refinePool(s->samples, s->model.diameter, s->scene->depth, s->scene->K, s->box, {truth}, o);
  members.front().score.score = 0; // (as a pool that fits badly)
  for (const double diameter : {0.0, double(NAN)})
    EXPECT_EQ(addBoxFittedMembers(s->samples, diameter, s->scene->depth, s->scene->K, s->box, o, members), 0u);
  const Box off{s->scene->K.width + 5, 10, 40, 40};
  EXPECT_EQ(addBoxFittedMembers(s->samples, s->model.diameter, s->scene->depth, s->scene->K, off, o, members), 0u);
  EXPECT_EQ(members.size(), 1u);
  std::printf("[ box    ] %d of 8 starts on the occluder end wrong alone; the box brings %d back\n", wrong, back);
  EXPECT_GE(wrong, 6);
  EXPECT_GE(back, wrong - 1);
}
