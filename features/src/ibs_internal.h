#pragma once
// Internal helpers of the IBS core (not installed).
#include <hocp/features/ibs.h>

#include <cmath>

namespace hocp {
namespace detail {

/** \brief Whether the depth gate keeps a point of depth z: |z - median| < phi (always
 *  when the gate is off). normalize() and centres given as points use this one rule. */
inline bool keptByDepthGate(double z, const NormalizationOptions& opt, double median)
{
  return !opt.depth_gate || std::abs(z - median) < opt.phi;
}

/** \brief Lattice coordinates of camera-frame point X under `nm`, rounded as normalize()
 *  rounds every kept point; `inv` = 1 / (nm.scale nm.alpha). `unit` gets X in the unit cube. */
inline Eigen::Vector3f latticeOf(const Eigen::Vector3d& X, const Normalization& nm, double inv,
                                 Eigen::Vector3d* unit = nullptr)
{
  const Eigen::Vector3d xn = (X - nm.centre) * inv + Eigen::Vector3d::Constant(0.5);
  if (unit)
    *unit = xn;
  return (xn * double(nm.N)).cast<float>();
}

/** \brief Calls fn(slot, basis value) for every vertex of A influencing u (up to 64). */
template <typename Fn>
inline void forEachInfluence(const ActiveLattice& A, const Eigen::Vector3d& u, Fn&& fn)
{
  if (!u.allFinite())
    return;
  const double fx = std::floor(u.x()), fy = std::floor(u.y()), fz = std::floor(u.z());
  double bx[4], by[4], bz[4];
  bsplineWeights(u.x() - fx, bx);
  bsplineWeights(u.y() - fy, by);
  bsplineWeights(u.z() - fz, bz);
  const int ix = int(fx), iy = int(fy), iz = int(fz);
  const int N = A.N();
  const auto& Z = A.slotZ();
  for (int a = 0; a < 4; ++a) {
    const int x = ix - 1 + a;
    if (x < -1 || x > N + 1)
      continue;
    for (int b = 0; b < 4; ++b) {
      const int y = iy - 1 + b;
      if (y < -1 || y > N + 1)
        continue;
      const double bxy = bx[a] * by[b];
      const std::uint32_t e = A.columnEnd(x, y);
      for (std::uint32_t s = A.columnBegin(x, y); s < e; ++s) {
        const int dz = Z[s] - (iz - 1);
        if (dz < 0)
          continue;
        if (dz > 3)
          break;
        fn(s, bxy * bz[dz]);
      }
    }
  }
}

} // namespace detail
} // namespace hocp
