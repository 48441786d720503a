// Explicit instantiations of pcl::IterativeHoughForestRegistration, and the intrinsics fit.
#include <hocp/registration/impl/ihf_registration.hpp>

#include <Eigen/Dense>

namespace hocp::detail {

Intrinsics fitIntrinsics(const std::vector<Eigen::Vector3f>& pts, int width, int height)
{
  // u = fx (x / z) + cx for every valid point at column u: two 2-parameter line fits.
  Eigen::Matrix2d Ax = Eigen::Matrix2d::Zero(), Ay = Eigen::Matrix2d::Zero();
  Eigen::Vector2d bx = Eigen::Vector2d::Zero(), by = Eigen::Vector2d::Zero();
  std::size_t n = 0;
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      const Eigen::Vector3f& p = pts[std::size_t(v) * width + u];
      if (!p.allFinite() || !(p.z() > 0))
        continue;
      const double a = p.x() / p.z(), b = p.y() / p.z();
      Ax += Eigen::Vector2d(a, 1) * Eigen::RowVector2d(a, 1);
      bx += Eigen::Vector2d(a, 1) * u;
      Ay += Eigen::Vector2d(b, 1) * Eigen::RowVector2d(b, 1);
      by += Eigen::Vector2d(b, 1) * v;
      ++n;
    }
  if (n < 10 || std::abs(Ax.determinant()) < 1e-12 || std::abs(Ay.determinant()) < 1e-12)
    throw Error("cannot infer the intrinsics from the organized target (too few valid points); "
                "call setIntrinsics()");
  const Eigen::Vector2d sx = Ax.ldlt().solve(bx), sy = Ay.ldlt().solve(by);
  Intrinsics K;
  K.fx = sx[0];
  K.cx = sx[1];
  K.fy = sy[0];
  K.cy = sy[1];
  K.width = width;
  K.height = height;
  K.pixel_center = 0.0;
  K.validate();
  return K;
}

} // namespace hocp::detail

template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZ>;
template class pcl::IterativeHoughForestRegistration<pcl::PointXYZ, pcl::PointXYZRGBA>;
