// Hough-forest building blocks: mean shift on votes with outliers, split quality.
#include <hocp/ml/mean_shift.h>
#include <hocp/ml/split_quality.h>

#include <gtest/gtest.h>

#include <random>

using namespace hocp::ml;

namespace {
Eigen::Quaternionf randomRotation(std::mt19937& rng)
{
  std::normal_distribution<float> n(0, 1);
  Eigen::Quaternionf q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized();
}

Eigen::Quaternionf perturb(const Eigen::Quaternionf& q, double sigma_rad, std::mt19937& rng)
{
  std::normal_distribution<double> n(0, sigma_rad);
  const Eigen::Vector3d w(n(rng), n(rng), n(rng));
  const Eigen::Quaternionf d(Eigen::AngleAxisd(w.norm(), w.norm() > 0 ? w.normalized() : Eigen::Vector3d::UnitX()).cast<float>());
  return (q * d).normalized();
}
} // namespace

TEST(MeanShift, FindsTheStrongestCentreAmongOutliers)
{
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0, 0.004f);
  std::uniform_real_distribution<float> u(-0.3f, 0.3f);
  const Eigen::Vector3f a(0.05f, -0.02f, 0.8f), b(-0.1f, 0.05f, 0.9f);
  std::vector<Eigen::Vector3f> votes;
  std::vector<float> w;
  for (int i = 0; i < 600; ++i) {
    votes.push_back(a + Eigen::Vector3f(n(rng), n(rng), n(rng)));
    w.push_back(1.f);
  }
  for (int i = 0; i < 400; ++i) {
    votes.push_back(b + Eigen::Vector3f(n(rng), n(rng), n(rng)));
    w.push_back(1.f);
  }
  for (int i = 0; i < 1500; ++i) { // 60% of the votes are uniform clutter
    votes.push_back(Eigen::Vector3f(u(rng), u(rng), 0.85f + u(rng)));
    w.push_back(1.f);
  }
  MeanShiftOptions o;
  o.sigma = 0.01;
  const auto modes = translationModes(votes, w, o);
  ASSERT_GE(modes.size(), 2u);
  EXPECT_LT((modes[0].position - a).norm(), 0.002f);
  EXPECT_LT((modes[1].position - b).norm(), 0.002f);
  EXPECT_GT(modes[0].mass, modes[1].mass);
  // Weights matter: making cluster b heavier swaps the order.
  for (int i = 600; i < 1000; ++i)
    w[i] = 3.f;
  EXPECT_LT((translationModes(votes, w, o)[0].position - b).norm(), 0.002f);
  EXPECT_TRUE(translationModes({}, {}, o).empty());
}

TEST(MeanShift, RotationModeIgnoresQuaternionSignAndOutliers)
{
  std::mt19937 rng(5);
  const Eigen::Quaternionf q0 = randomRotation(rng);
  std::vector<Eigen::Quaternionf> votes;
  std::vector<float> w;
  for (int i = 0; i < 300; ++i) {
    Eigen::Quaternionf q = perturb(q0, 5.0 * M_PI / 180, rng);
    if (i % 2)
      q.coeffs() = -q.coeffs(); // the same rotation
    votes.push_back(q);
    w.push_back(1.f);
  }
  for (int i = 0; i < 600; ++i) {
    votes.push_back(randomRotation(rng));
    w.push_back(1.f);
  }
  MeanShiftOptions o;
  o.sigma = 12.0 * M_PI / 180;
  o.max_seeds = 40;
  const auto modes = rotationModes(votes, w, o);
  ASSERT_FALSE(modes.empty());
  EXPECT_LT(rotationAngle(modes[0].rotation, q0), 2.0 * M_PI / 180);
}

TEST(SplitQuality, TheSeparatingResponseWins)
{
  // Two clusters of offsets and rotations. The "good" response is low for cluster A and
  // high for B; the "bad" response is random.
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 0.003);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Eigen::Vector3d> off, rot;
  std::vector<float> good, bad;
  for (int i = 0; i < 200; ++i) {
    const bool in_a = i < 100;
    off.push_back(Eigen::Vector3d(in_a ? 0.05 : -0.05, 0, 0) + Eigen::Vector3d(n(rng), n(rng), n(rng)));
    rot.push_back(Eigen::Vector3d(in_a ? 0.3 : -0.3, 0, 0) + 3 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
    good.push_back(in_a ? u(rng) : 2 + u(rng));
    bad.push_back(3 * u(rng));
  }
  std::vector<float> taus;
  for (int k = 1; k < 30; ++k)
    taus.push_back(k * 0.1f);
  const double reg_o = 1e-6, reg_r = std::pow(M_PI / 180, 2);
  const SplitScore sg = bestThreshold(good, off, rot, taus, 5, reg_o, reg_r);
  const SplitScore sb = bestThreshold(bad, off, rot, taus, 5, reg_o, reg_r);
  EXPECT_EQ(sg.left_count, 100);
  EXPECT_GE(sg.threshold, 1.0f);
  EXPECT_LT(sg.threshold, 2.0f);
  EXPECT_GT(sg.gain, sb.gain + 1.0);
  // A threshold that leaves a child below min_child is never chosen.
  EXPECT_LT(bestThreshold(good, off, rot, {0.0f, 10.0f}, 5, reg_o, reg_r).gain, -1e299);
}

TEST(SplitQuality, RotationLogIsTheRelativeAngleAxis)
{
  const Eigen::Quaternionf m(Eigen::AngleAxisf(0.4f, Eigen::Vector3f::UnitY()));
  const Eigen::Quaternionf q = m * Eigen::Quaternionf(Eigen::AngleAxisf(0.25f, Eigen::Vector3f::UnitZ()));
  const Eigen::Vector3d r = rotationLog(m, q);
  EXPECT_NEAR(r.z(), 0.25, 1e-5);
  EXPECT_NEAR(r.head<2>().norm(), 0.0, 1e-5);
  Eigen::Quaternionf neg = q;
  neg.coeffs() = -q.coeffs();
  EXPECT_NEAR((rotationLog(m, neg) - r).norm(), 0.0, 1e-5);
}
