// The generated demo object and cluttered scenes: geometry that the demo and the
// registration tests rely on.
#include <hocp/render/synthetic.h>

#include <gtest/gtest.h>

using namespace hocp;

TEST(Synthetic, DemoObjectIsCentredAndAsymmetric)
{
  const Mesh m = makeDemoObject();
  EXPECT_GT(countValidTriangles(m), 100u);
  EXPECT_LT(m.bounds().center().norm(), 1e-6);
  EXPECT_NEAR(m.diameter(), 0.16, 0.04);
  // Mirror x -> -x changes the silhouette seen from the top: the object is not symmetric.
  const DepthRenderer r(Intrinsics::linemod());
  Pose top = lookAtPose({0, 0, 1}, 0.6, 0);
  Pose mirrored_top = top;
  mirrored_top.linear() = top.linear() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const DepthImage a = r.render(m, top), b = r.render(m, mirrored_top);
  int differ = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i)
    differ += std::abs(a.data[i] - b.data[i]) > 0.005f;
  EXPECT_GT(differ, 500) << "a half-turn about z must look different";
}

TEST(Synthetic, SceneStandsObjectOnTableAndOccludesIt)
{
  const Mesh m = makeDemoObject();
  ClutteredSceneOptions o;
  o.seed = 7;
  const auto s = makeClutteredScene(m, o);
  ASSERT_FALSE(s->object_box.empty());
  EXPECT_GT(s->visible_fraction, 0.2);
  EXPECT_LT(s->visible_fraction, 0.999) << "the occluder must hide part of the object";
  EXPECT_NEAR(s->object_pose.translation().norm(), o.camera_distance, 0.01);
  // Table pixels (label 2) lie on the plane through the object's base.
  const Eigen::Vector3d base_normal_cam = s->object_pose.linear() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d base_point_cam = s->object_pose * Eigen::Vector3d(0, 0, m.bounds().min().z());
  int table = 0;
  for (int y = 0; y < s->K.height; y += 5)
    for (int x = 0; x < s->K.width; x += 5)
      if (s->labels(x, y) == 2) {
        const Eigen::Vector3d p = s->K.backproject(x, y, s->depth(x, y));
        EXPECT_NEAR((p - base_point_cam).dot(base_normal_cam), 0.0, 1e-4);
        ++table;
      }
  EXPECT_GT(table, 1000);

  ClutteredSceneOptions clean = o;
  clean.distractors = 0;
  clean.occluder = false;
  EXPECT_NEAR(makeClutteredScene(m, clean)->visible_fraction, 1.0, 1e-9);
}
