// Renderer tests: analytic depth of known solids, silhouettes, occlusion, units, views.
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/view_sphere.h>

#include <pcl/io/pcd_io.h>
#include <pcl/range_image/range_image_planar.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>

using namespace hocp;
using hocp::test::expectErrorMentioning;

namespace {

Pose makePose(const Eigen::Vector3d& axis, double angle, const Eigen::Vector3d& t)
{
  Pose T = Pose::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

// Exact ray cast against an oriented box (slab method); returns the depth z of the hit.
std::optional<double> rayBoxDepth(const Intrinsics& K, int i, int j, const Pose& pose, const Eigen::Vector3d& half)
{
  const Eigen::Vector3d dir_cam = K.backproject(i, j, 1.0); // z = 1 along the ray
  const Pose inv = pose.inverse();
  const Eigen::Vector3d o = inv.translation();
  const Eigen::Vector3d d = inv.linear() * dir_cam;
  double t0 = 0, t1 = 1e9;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (std::abs(o[a]) > half[a])
        return std::nullopt;
      continue;
    }
    double ta = (-half[a] - o[a]) / d[a], tb = (half[a] - o[a]) / d[a];
    if (ta > tb)
      std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1)
    return std::nullopt;
  return t0; // dir_cam has z = 1, so the ray parameter is the depth
}

} // namespace

TEST(Renderer, RotatedBoxMatchesRayCastDepth)
{
  const Intrinsics K = Intrinsics::linemod();
  const Eigen::Vector3d size(0.12, 0.08, 0.1);
  const Mesh box = makeBox(size.cast<float>());
  const Pose pose = makePose({1, 2, 0.5}, 0.7, {0.03, -0.02, 0.8});
  const DepthImage depth = DepthRenderer(K).render(box, pose);

  int both = 0, mismatched_coverage = 0;
  double max_err = 0;
  for (int j = 0; j < K.height; ++j)
    for (int i = 0; i < K.width; ++i) {
      const auto z = rayBoxDepth(K, i, j, pose, size / 2);
      const bool rendered = depth(i, j) > 0;
      if (z && rendered) {
        ++both;
        max_err = std::max(max_err, std::abs(*z - depth(i, j)));
      }
      else if (z.has_value() != rendered)
        ++mismatched_coverage;
    }
  EXPECT_GT(both, 5000);
  EXPECT_LT(max_err, 1e-4) << "depth must be sub-millimetre (here: sub-0.1 mm) exact";
  // Only pixels whose sample point lies within float rounding of an edge may disagree.
  EXPECT_LE(mismatched_coverage, 4);
}

TEST(Renderer, SphereSilhouetteAreaMatchesProjection)
{
  const Intrinsics K = Intrinsics::linemod();
  const double r = 0.05, z0 = 0.6;
  const Mesh sphere = makeUVSphere(float(r), 96, 192);
  Pose pose = Pose::Identity();
  // Put the centre on the ray through the principal point so the silhouette is an ellipse.
  pose.translation() = Eigen::Vector3d(0, 0, z0);
  const DepthImage depth = DepthRenderer(K).render(sphere, pose);
  int area = 0;
  for (float z : depth.data)
    area += z > 0;
  const double tan_a = r / std::sqrt(z0 * z0 - r * r);
  const double expected = M_PI * K.fx * K.fy * tan_a * tan_a;
  EXPECT_NEAR(area / expected, 1.0, 0.01) << "area " << area << " expected " << expected;
  // The depth at the centre pixel is the sphere's near point.
  const int ci = int(std::floor(K.cx)), cj = int(std::floor(K.cy));
  EXPECT_NEAR(depth(ci, cj), z0 - r, 5e-4);
}

TEST(Renderer, NearerObjectOccludesAndLabelsFollow)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh big = makeBox({0.2f, 0.2f, 0.02f});
  const Mesh small = makeBox({0.05f, 0.05f, 0.02f});
  Pose far = Pose::Identity(), near = Pose::Identity();
  far.translation() = Eigen::Vector3d(0, 0, 1.0);
  near.translation() = Eigen::Vector3d(0, 0, 0.7);
  DepthImage depth;
  LabelImage labels;
  // Draw order must not matter: the far box is drawn last.
  DepthRenderer(K).render({{&small, near, 2}, {&big, far, 1}}, depth, &labels);
  const int ci = int(K.cx), cj = int(K.cy);
  EXPECT_EQ(labels(ci, cj), 2);
  EXPECT_NEAR(depth(ci, cj), 0.69, 1e-5);
  EXPECT_EQ(labels(ci + 40, cj), 1); // 40 px: beyond the small box (~21 px), inside the big (~57)
  EXPECT_NEAR(depth(ci + 40, cj), 0.99, 1e-5);
  EXPECT_EQ(labels(5, 5), 0);
  EXPECT_EQ(depth(5, 5), 0.f);
  const Box b = labelBox(labels, 2);
  EXPECT_NEAR(b.width, 0.05 / 0.69 * K.fx, 2.0);
}

// renderBox() draws only a box, into a box-sized image: every pixel is the whole render's,
// bit for bit (inference compares hypotheses with the crop this way), for a box inside the
// image, one partly outside (clipped), one holding only part of an object, and none.
TEST(Renderer, BoxRenderIsTheWholeRenderInsideTheBox)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh big = makeBox({0.2f, 0.2f, 0.02f});
  const Mesh small = makeBox({0.05f, 0.05f, 0.02f});
  const std::vector<RenderItem> items{{&small, makePose({1, 1, 0}, 0.6, {0.02, 0.01, 0.7}), 2},
                                      {&big, makePose({0, 1, 1}, 0.4, {-0.03, 0, 1.0}), 1}};
  const DepthRenderer r(K);
  DepthImage whole, part;
  LabelImage whole_labels, part_labels;
  r.render(items, whole, &whole_labels);
  std::size_t object_pixels = 0;
  for (const Box& box : {Box{250, 180, 140, 120}, Box{-30, 400, 200, 200}, Box{300, 230, 20, 15}}) {
    r.renderBox(items, box, part, &part_labels);
    const Box clipped = box.clipped(K.width, K.height);
    ASSERT_EQ(part.width, clipped.width);
    ASSERT_EQ(part.height, clipped.height);
    for (int y = 0; y < clipped.height; ++y)
      for (int x = 0; x < clipped.width; ++x) {
        ASSERT_EQ(part(x, y), whole(clipped.x + x, clipped.y + y)) << "pixel " << x << ", " << y;
        ASSERT_EQ(part_labels(x, y), whole_labels(clipped.x + x, clipped.y + y));
        object_pixels += part(x, y) > 0;
      }
  }
  EXPECT_GT(object_pixels, 1000u);                              // the boxes hold the objects, not only background
  r.renderBox(items, Box{700, 10, 50, 50}, part, &part_labels); // outside the image
  EXPECT_TRUE(part.empty());
  EXPECT_TRUE(part_labels.empty());
}

TEST(Renderer, PlaneCrossingTheNearPlaneIsClipped)
{
  // A floor that extends behind the camera: the visible part must still render with
  // the exact plane depth, and nothing behind the camera may appear.
  const Intrinsics K = Intrinsics::linemod();
  const Mesh floor = makePlane(20.f, 20.f);
  // Plane y = 0.3 in the camera frame (below the camera), normal -y.
  const Pose pose = makePose({1, 0, 0}, M_PI / 2, {0, 0.3, 0});
  const DepthImage depth = DepthRenderer(K).render(floor, pose);
  int checked = 0;
  for (int j = 0; j < K.height; ++j)
    for (int i = 0; i < K.width; i += 7) {
      const Eigen::Vector3d ray = K.backproject(i, j, 1.0);
      if (ray.y() <= 1e-3) {
        EXPECT_EQ(depth(i, j), 0.f) << "pixel " << i << "," << j << " looks above the floor";
        continue;
      }
      const double z = 0.3 / ray.y();
      if (z > 9.0)
        continue; // beyond the plane's extent
      ASSERT_GT(depth(i, j), 0.f) << i << "," << j;
      EXPECT_NEAR(depth(i, j), z, 1e-4 * z);
      ++checked;
    }
  EXPECT_GT(checked, 1000);
}

TEST(Renderer, DepthToCloudAndRangeImageAgree)
{
  const Intrinsics K = Intrinsics::linemod();
  const Mesh box = makeBox({0.3f, 0.3f, 0.01f});
  Pose pose = Pose::Identity();
  pose.translation() = Eigen::Vector3d(0, 0, 0.905);
  const DepthImage depth = DepthRenderer(K).render(box, pose);
  const auto cloud = depthToCloud(depth, K);
  ASSERT_EQ(cloud->width, 640u);
  ASSERT_EQ(cloud->height, 480u);
  EXPECT_FALSE(cloud->is_dense);
  EXPECT_TRUE(std::isnan(cloud->at(0, 0).z));
  const auto& p = cloud->at(320, 240);
  EXPECT_NEAR(p.z, 0.9, 1e-5);
  // The point projects back to the centre of its pixel.
  const Eigen::Vector2d uv = K.project(p.getVector3fMap().cast<double>());
  EXPECT_NEAR(uv.x(), 320.5, 1e-3);
  EXPECT_NEAR(uv.y(), 240.5, 1e-3);

  const auto ri = depthToRangeImagePlanar(depth, K);
  ASSERT_EQ(ri->width, 640u);
  const auto& q = ri->at(320, 240);
  EXPECT_NEAR(q.x, p.x, 1e-4);
  EXPECT_NEAR(q.y, p.y, 1e-4);
  EXPECT_NEAR(q.z, p.z, 1e-4);

  const Box b{300, 200, 40, 40};
  EXPECT_EQ(depthToCloud(depth, K, b)->size(), 1600u);
  EXPECT_EQ(depthToCloud(depth, K, Box{700, 500, 10, 10})->size(), 0u); // outside image
}

TEST(Renderer, RejectsAbsurdIntrinsics)
{
  Intrinsics K = Intrinsics::linemod();
  K.fx = -1;
  EXPECT_THROW(DepthRenderer{K}, Error);
  K = Intrinsics::linemod();
  K.width = 0;
  EXPECT_THROW(DepthRenderer{K}, Error);
  K = Intrinsics::linemod();
  K.cy = std::nan("");
  EXPECT_THROW(DepthRenderer{K}, Error);
}

TEST(Mesh, UnitsAreExplicit)
{
  const std::string path = testing::TempDir() + "/hocp_cube_mm.ply";
  {
    std::ofstream f(path);
    f << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
         "property float z\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n";
    const Mesh cube = makeBox({100.f, 100.f, 100.f}); // a 10 cm cube written in mm
    for (const auto& v : cube.vertices)
      f << v.x() << " " << v.y() << " " << v.z() << "\n";
    for (const auto& t : cube.triangles)
      f << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  }
  const Mesh autod = loadMesh(path, LengthUnit::Auto);
  EXPECT_NEAR(autod.bounds().sizes().x(), 0.1, 1e-6);
  const Mesh mm = loadMesh(path, LengthUnit::Millimetres);
  EXPECT_NEAR(mm.bounds().sizes().x(), 0.1, 1e-6);
  const Mesh m = loadMesh(path, LengthUnit::Metres);
  EXPECT_NEAR(m.bounds().sizes().x(), 100.0, 1e-4);
  std::remove(path.c_str());
}

TEST(Mesh, LoadsObjFilesToo)
{
  const std::string path = testing::TempDir() + "/hocp_tetra.obj";
  {
    std::ofstream f(path);
    f << "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  }
  const Mesh m = loadMesh(path, LengthUnit::Metres);
  EXPECT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.triangles.size(), 4u);
  EXPECT_NEAR(m.bounds().sizes().x(), 0.1, 1e-6);
  std::remove(path.c_str());
}

TEST(Mesh, BadFilesGiveClearErrors)
{
  EXPECT_THROW(loadMesh("/nonexistent/model.ply"), Error);
  const std::string path = testing::TempDir() + "/hocp_points_only.ply";
  {
    std::ofstream f(path);
    f << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
  }
  expectErrorMentioning([&] { loadMesh(path); }, {path, "no usable triangles"});
  std::remove(path.c_str());
}

namespace {
// An ASCII PLY with the given vertex lines and triangles.
std::string writePly(const std::string& name, const std::vector<std::string>& vertices,
                     const std::vector<Eigen::Vector3i>& faces)
{
  const std::string path = testing::TempDir() + "/" + name;
  std::ofstream f(path);
  f << "ply\nformat ascii 1.0\nelement vertex " << vertices.size()
    << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << faces.size()
    << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& v : vertices)
    f << v << "\n";
  for (const auto& t : faces)
    f << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  return path;
}
const std::vector<std::string> kTetra = {"0 0 0", "0.1 0 0", "0 0.1 0", "0 0 0.1"};
const std::vector<Eigen::Vector3i> kTetraFaces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
} // namespace

TEST(Mesh, NonFiniteVerticesUsedByFacesAreRefused)
{
  auto verts = kTetra;
  verts.push_back("0.05 nan 0.05"); // vertex 4, used by one face below
  auto faces = kTetraFaces;
  faces.emplace_back(1, 4, 2);
  const std::string path = writePly("hocp_nan_vertex.ply", verts, faces);
  expectErrorMentioning([&] { loadMesh(path, LengthUnit::Metres); }, {path, "vertex 4", "not finite"});
  // The same NaN vertex with no face on it is harmless: the mesh loads.
  const std::string unused = writePly("hocp_nan_unused.ply", verts, kTetraFaces);
  const Mesh m = loadMesh(unused, LengthUnit::Metres);
  EXPECT_EQ(m.triangles.size(), 4u);
  EXPECT_NEAR(m.bounds().sizes().x(), 0.1, 1e-6);
  EXPECT_TRUE(std::isfinite(m.diameter()));
  std::remove(path.c_str());
  std::remove(unused.c_str());
}

TEST(Mesh, ZeroAreaFacesAreDropped)
{
  auto verts = kTetra;
  verts.push_back("0.05 0 0"); // vertex 4: on the edge 0-1, so face (0, 4, 1) is a sliver of area 0
  auto faces = kTetraFaces;
  faces.emplace_back(0, 4, 1);
  faces.emplace_back(2, 2, 3); // a repeated index
  const std::string path = writePly("hocp_zero_area.ply", verts, faces);
  const Mesh m = loadMesh(path, LengthUnit::Metres);
  ASSERT_EQ(m.triangles.size(), 4u) << "only the four tetrahedron faces remain";
  EXPECT_EQ(countValidTriangles(m), 4u);
  for (const auto& t : m.triangles)
    EXPECT_GT((m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).norm(), 0.f);
  // Only zero-area faces: nothing is left, and the error says why.
  const std::string flat = writePly("hocp_all_zero_area.ply", verts, {{0, 4, 1}, {2, 2, 3}});
  expectErrorMentioning([&] { loadMesh(flat, LengthUnit::Metres); }, {"no usable triangles", flat});
  std::remove(path.c_str());
  std::remove(flat.c_str());
}

TEST(Camera, DepthUnitsAreCheckedBothWays)
{
  EXPECT_NO_THROW(checkDepthUnits(0.8, "scene.png")) << "a metric depth passes";
  EXPECT_NO_THROW(checkDepthUnits(0.3, "scene.png"));
  EXPECT_NO_THROW(checkDepthUnits(6.0, "scene.png"));
  EXPECT_NO_THROW(checkDepthUnits(0.0, "scene.png")) << "no depth is the caller's to report";
  auto refused = [](double z, const std::string& expect) {
    expectErrorMentioning([&] { checkDepthUnits(z, "scene.png"); }, {"scene.png", expect});
  };
  refused(800.0, "millimetres given as metres");      // 0.8 m in mm, read as metres
  refused(0.0008, "metres stored where millimetres"); // 0.8 m in metres, read as mm
  // medianValidDepth ignores holes and NaN, and is not moved by a few outliers.
  DepthImage d(10, 10, 0.f);
  EXPECT_EQ(medianValidDepth(d), 0.0);
  for (int i = 0; i < 50; ++i)
    d.data[std::size_t(i)] = 0.8f;
  d.data[50] = std::nanf("");
  d.data[51] = 900.f;
  EXPECT_FLOAT_EQ(float(medianValidDepth(d)), 0.8f);
}

TEST(Mesh, ModelSizeInTheWrongUnitIsRefusedBothWays)
{
  for (double d : {0.17, 0.005, 5.0}) // an ape, and the two ends of the plausible range
    EXPECT_NO_THROW(checkModelSize(d, "ape.ply", "small", "large")) << d << " m";
  // A 170 mm ape in metres read as millimetres, and in millimetres read as metres.
  expectErrorMentioning([] { checkModelSize(0.17e-3, "ape.ply", "give mm", "give m"); },
                        {"ape.ply", "0.17 mm across", "probably in metres", "give mm"});
  expectErrorMentioning([] { checkModelSize(170, "ape.ply", "give mm", "give m"); },
                        {"ape.ply", "1.7e+05 mm across", "probably in millimetres", "give m)"});
  expectErrorMentioning([] { checkModelSize(std::nan(""), "ape.ply", "small", "large"); }, {"ape.ply"});
}

TEST(Camera, PrincipalPointFarOutsideTheImageIsRefused)
{
  Intrinsics K = Intrinsics::linemod();
  EXPECT_NO_THROW(K.validate());
  for (double cx : {1e9, -1e9, 1e6}) {
    K = Intrinsics::linemod();
    K.cx = cx;
    expectErrorMentioning([&] { K.validate(); }, {"principal point"});
  }
  K = Intrinsics::linemod();
  K.cy = 1e9;
  EXPECT_THROW(K.validate(), Error);
  EXPECT_THROW(DepthRenderer{K}, Error);
  K = Intrinsics::linemod();
  // A 39x50 crop near the image's corner keeps the image's principal point, far outside it.
  K.cx = -300;
  K.cy = 400;
  K.width = 39;
  K.height = 50;
  EXPECT_NO_THROW(K.validate());
}

TEST(Camera, ProjectedBoxOfKnownPoints)
{
  // A camera with f = 100 and the principal point at (50.5, 40.5): a point at (x, y, 1 m)
  // lands at pixel index (100 x + 50, 100 y + 40) (BOP's pixel centre 0.5).
  Intrinsics K;
  K.fx = K.fy = 100;
  K.cx = 50.5;
  K.cy = 40.5;
  K.width = 100;
  K.height = 80;
  const std::vector<Eigen::Vector3f> square = {{-0.1f, -0.1f, 0}, {0.1f, -0.1f, 0}, {0.1f, 0.2f, 0}, {-0.1f, 0.2f, 0}};
  Pose at_1m = Pose::Identity();
  at_1m.translation() = Eigen::Vector3d(0, 0, 1);
  const Box b = projectedBox(square, at_1m, K);
  EXPECT_EQ(b.x, 40);
  EXPECT_EQ(b.y, 30);
  EXPECT_EQ(b.width, 21);  // pixels 40..60
  EXPECT_EQ(b.height, 31); // pixels 30..60
  // Grown by 10% of the 20 x 30 pixel extent on each side.
  const Box g = projectedBox(square, at_1m, K, 0.1);
  EXPECT_EQ(g.x, 38);
  EXPECT_EQ(g.y, 27);
  EXPECT_EQ(g.width, 25);
  EXPECT_EQ(g.height, 37);
  // Not clipped: the caller clips (the box of an object partly out of view).
  Pose aside = at_1m;
  aside.translation().x() = 0.5;
  EXPECT_EQ(projectedBox(square, aside, K).x, 90);
  EXPECT_EQ(projectedBox(square, aside, K).clipped(K.width, K.height).width, 10);
  // At or behind the camera there is no box; non-finite points are skipped.
  EXPECT_TRUE(projectedBox(square, Pose::Identity(), K).empty());
  Pose behind = at_1m;
  behind.translation().z() = -1;
  EXPECT_TRUE(projectedBox(square, behind, K).empty());
  EXPECT_TRUE(projectedBox({}, at_1m, K).empty());
  std::vector<Eigen::Vector3f> with_nan = square;
  with_nan.push_back(Eigen::Vector3f::Constant(std::nanf("")));
  EXPECT_EQ(projectedBox(with_nan, at_1m, K).width, 21);
}

TEST(Camera, PointsToDepthInvertsDepthToPoints)
{
  const Intrinsics K = Intrinsics::linemod();
  DepthImage depth(K.width, K.height, 0.f);
  for (int y = 100; y < 200; ++y)
    for (int x = 300; x < 420; ++x)
      depth(x, y) = 0.7f + 0.001f * float(x - 300);
  const DepthImage back = pointsToDepth(depthToPoints(depth, K), K.width, K.height);
  ASSERT_EQ(back.width, K.width);
  ASSERT_EQ(back.height, K.height);
  for (std::size_t i = 0; i < depth.data.size(); ++i)
    ASSERT_NEAR(back.data[i], depth.data[i], 1e-6f) << "pixel " << i;
  expectErrorMentioning([&] { pointsToDepth(std::vector<Eigen::Vector3f>(10), 4, 3); }, {"10 points", "4 x 3"});
}

TEST(Pcd, LoadPcdXyzChecksTheFileFirst)
{
  const std::string dir = testing::TempDir();
  auto refused = [](const std::string& path, const std::string& expect) {
    expectErrorMentioning([&] { loadPcdXyz(path, "--scene"); }, {path, "--scene", expect});
  };
  refused(dir + "/hocp_missing.pcd", "no such file");
  const std::string json = dir + "/hocp_not_a_cloud.pcd";
  std::ofstream(json) << "{\"fx\": 572.4, \"fy\": 573.6, \"cx\": 325.3, \"cy\": 242.0}\n";
  refused(json, "not a PCD file");
  const std::string huge = dir + "/hocp_huge.pcd";
  std::ofstream(huge) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                         "WIDTH 1000000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1000000000\n"
                         "DATA binary\n0123456789ab";
  refused(huge, "claims 1000000000 points");
  std::ofstream(huge) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                         "WIDTH 1000000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1000000000\n"
                         "DATA binary_compressed\n0123456789ab";
  refused(huge, "claims 1000000000 points");
  const std::string no_z = dir + "/hocp_no_z.pcd";
  std::ofstream(no_z) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\n"
                         "WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n0 0\n1 1\n";
  refused(no_z, "no x, y and z");
  const std::string good = dir + "/hocp_good.pcd";
  std::ofstream(good) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                         "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n"
                         "0.1 0.2 0.8\n-0.1 0 0.9\n0 0.05 1.25\n";
  const auto cloud = loadPcdXyz(good, "--scene");
  ASSERT_EQ(cloud.size(), 3u);
  EXPECT_FLOAT_EQ(cloud[0].z, 0.8f);
  EXPECT_FLOAT_EQ(cloud[1].x, -0.1f);
  EXPECT_FLOAT_EQ(cloud[2].z, 1.25f);
  // Files PCL writes itself, binary and compressed, pass the header check.
  pcl::PointCloud<pcl::PointXYZ> ramp;
  for (int i = 0; i < 500; ++i)
    ramp.push_back(pcl::PointXYZ(0.001f * float(i), 0.f, 0.8f));
  const std::string binary = dir + "/hocp_binary.pcd", compressed = dir + "/hocp_compressed.pcd";
  ASSERT_EQ(pcl::io::savePCDFileBinary(binary, ramp), 0);
  ASSERT_EQ(pcl::io::savePCDFileBinaryCompressed(compressed, ramp), 0);
  for (const std::string& p : {binary, compressed}) {
    const auto back = loadPcdXyz(p, "--scene");
    ASSERT_EQ(back.size(), ramp.size()) << p;
    EXPECT_FLOAT_EQ(back[499].x, 0.499f) << p;
  }
  for (const std::string& p : {json, huge, no_z, good, binary, compressed})
    std::remove(p.c_str());
}

TEST(Mesh, LmoModelLoadsInMetresWithItsDiameter)
{
  const Mesh ape = loadMesh(std::string(HOCP_SHARED_DATA) + "/lmo/models/obj_000001.ply", LengthUnit::Millimetres);
  EXPECT_GT(ape.triangles.size(), 1000u);
  EXPECT_NEAR(ape.diameter(), 0.102099, 0.102099 * 0.02); // models_info.json
}

TEST(ViewSphere, CountsAndLookAt)
{
  const int expected[] = {12, 42, 162, 642};
  for (int l = 0; l <= 3; ++l)
    EXPECT_EQ(icosphereDirections(l).size(), std::size_t(expected[l]));
  ViewSphereOptions o;
  o.level = 2;
  o.min_elevation_deg = 0;
  o.max_elevation_deg = 90;
  o.rolls_deg = {-15, 0, 15};
  o.radii = {0.6, 0.9};
  const auto views = sampleViewSphere(o);
  ASSERT_FALSE(views.empty());
  for (const auto& v : views) {
    EXPECT_GE(v.direction.z(), -1e-9);
    const Eigen::Vector3d c = v.object_to_camera * Eigen::Vector3d::Zero();
    EXPECT_NEAR(c.x(), 0, 1e-9);
    EXPECT_NEAR(c.y(), 0, 1e-9);
    EXPECT_NEAR(c.z(), v.radius, 1e-9);
    const Eigen::Vector3d eye = v.object_to_camera.inverse().translation();
    EXPECT_NEAR((eye - v.radius * v.direction).norm(), 0, 1e-9);
    EXPECT_NEAR(v.object_to_camera.linear().determinant(), 1.0, 1e-9);
  }
  EXPECT_EQ(views.size() % 6, 0u); // 3 rolls x 2 radii per direction
  // Without roll, the model's +z points up in the image (-y) for a side view.
  const Pose side = lookAtPose({1, 0, 0}, 1.0, 0);
  EXPECT_LT((side.linear() * Eigen::Vector3d::UnitZ()).y(), -0.99);
}
