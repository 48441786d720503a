// The two weight solvers of the IBS: least squares (LSCG on the stacked sparse system) and
// the multilevel B-spline approximation of Lee, Wolberg and Shin (1997).
#include <hocp/features/ibs.h>
#include <hocp/core/stopwatch.h>

#include "ibs_internal.h"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <string>

namespace hocp {
namespace {

struct Constraint {
  Eigen::Vector3d u;
  double t;
};

void makeConstraints(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& u,
                     const std::vector<Eigen::Vector3f>& normals, double delta, std::vector<Constraint>& out,
                     const char* who)
{
  if (A.empty())
    throw Error(std::string(who) + ": the active lattice is empty");
  if (normals.size() != u.size())
    throw Error(std::string(who) + ": " + std::to_string(normals.size()) + " normals for " + std::to_string(u.size()) +
                " points");
  if (!(delta > 0))
    throw Error(std::string(who) + ": delta must be > 0");
  out.clear();
  out.reserve(3 * u.size());
  for (std::size_t k = 0; k < u.size(); ++k) {
    if (!u[k].allFinite())
      continue;
    const Eigen::Vector3d p = u[k].cast<double>();
    out.push_back({p, 0.0});
    const Eigen::Vector3d n = normals[k].cast<double>();
    const double len = n.norm();
    if (!(len > 0) || !std::isfinite(len))
      continue;
    const Eigen::Vector3d d = n * (delta / len);
    out.push_back({p + d, delta});
    out.push_back({p - d, -delta});
  }
  if (out.empty())
    throw Error(std::string(who) + ": no finite data point");
}

void fitErrors(const ActiveLattice& A, const std::vector<Constraint>& cs, FitResult& r)
{
  double e2 = 0, s2 = 0;
  std::size_t ns = 0;
  for (const Constraint& c : cs) {
    const double f = evaluateIBS(A, r.weights, c.u);
    e2 += (f - c.t) * (f - c.t);
    if (c.t == 0.0) {
      s2 += f * f;
      ++ns;
    }
  }
  r.constraints = cs.size();
  r.rms_error = std::sqrt(e2 / double(cs.size()));
  r.surface_rms = ns ? std::sqrt(s2 / double(ns)) : 0.0;
}

} // namespace

FitResult fitLeastSquares(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& u,
                          const std::vector<Eigen::Vector3f>& normals, const FitOptions& opt)
{
  const auto t0 = StageClock::now();
  std::vector<Constraint> cs;
  makeConstraints(A, u, normals, opt.delta, cs, "fitLeastSquares");
  if (!(opt.lambda >= 0))
    throw Error("fitLeastSquares: lambda must be >= 0");
  const std::size_t M = cs.size(), nA = A.size();

  using Triplet = Eigen::Triplet<double, int>;
  std::vector<Triplet> trip;
  trip.reserve(M * 64 + nA * 24);
  Eigen::VectorXd rhs;
  std::vector<double> rhs_v;
  rhs_v.reserve(M + 6 * nA);
  const double sd = 1.0 / std::sqrt(double(M));
  int row = 0;
  for (const Constraint& c : cs) {
    detail::forEachInfluence(A, c.u, [&](std::uint32_t s, double b) { trip.emplace_back(row, int(s), b * sd); });
    rhs_v.push_back(c.t * sd);
    ++row;
  }
  // Discrete thin-plate term: second differences along each axis and mixed differences
  // (weight sqrt 2: f_xx^2 + f_yy^2 + f_zz^2 + 2 f_xy^2 + 2 f_xz^2 + 2 f_yz^2), only on
  // stencils whose vertices are all in A.
  if (opt.lambda > 0) {
    const double sr = std::sqrt(opt.lambda / double(nA));
    const double sm = sr * std::sqrt(2.0);
    for (std::size_t s = 0; s < nA; ++s) {
      const Eigen::Vector3i c = A.vertex(s);
      for (int ax = 0; ax < 3; ++ax) {
        const Eigen::Vector3i e = Eigen::Vector3i::Unit(ax);
        const long m = A.slotOf(c - e), p = A.slotOf(c + e);
        if (m >= 0 && p >= 0) {
          trip.emplace_back(row, int(m), sr);
          trip.emplace_back(row, int(s), -2 * sr);
          trip.emplace_back(row, int(p), sr);
          rhs_v.push_back(0);
          ++row;
        }
        for (int bx = ax + 1; bx < 3; ++bx) {
          const Eigen::Vector3i f = Eigen::Vector3i::Unit(bx);
          const long q1 = A.slotOf(c + e), q2 = A.slotOf(c + f), q3 = A.slotOf(c + e + f);
          if (q1 >= 0 && q2 >= 0 && q3 >= 0) {
            trip.emplace_back(row, int(s), sm);
            trip.emplace_back(row, int(q1), -sm);
            trip.emplace_back(row, int(q2), -sm);
            trip.emplace_back(row, int(q3), sm);
            rhs_v.push_back(0);
            ++row;
          }
        }
      }
    }
  }
  Eigen::SparseMatrix<double> S(row, int(nA));
  S.setFromTriplets(trip.begin(), trip.end());
  trip = {};
  rhs = Eigen::Map<Eigen::VectorXd>(rhs_v.data(), Eigen::Index(rhs_v.size()));

  Eigen::LeastSquaresConjugateGradient<Eigen::SparseMatrix<double>> lscg;
  lscg.setTolerance(opt.tolerance);
  lscg.setMaxIterations(opt.max_iterations);
  lscg.compute(S);
  Eigen::VectorXd x;
  if (opt.initial_guess) {
    if (opt.initial_guess->size() != nA)
      throw Error("fitLeastSquares: the initial guess does not match the lattice");
    Eigen::VectorXd g(static_cast<Eigen::Index>(nA));
    for (std::size_t s = 0; s < nA; ++s)
      g[Eigen::Index(s)] = (*opt.initial_guess)[s];
    x = lscg.solveWithGuess(rhs, g);
  }
  else {
    x = lscg.solve(rhs);
  }
  FitResult r;
  r.weights.resize(nA);
  for (std::size_t s = 0; s < nA; ++s)
    r.weights[s] = float(x[Eigen::Index(s)]);
  r.iterations = int(lscg.iterations());
  r.solver_error = lscg.error();
  fitErrors(A, cs, r);
  r.seconds = secondsSince(t0);
  return r;
}

namespace {

/** Dense control lattice of Nc cells per side: vertices -1 .. Nc+1, z fastest. */
struct DenseLattice {
  int Nc = 0;
  std::vector<double> phi;
  explicit DenseLattice(int n = 0) : Nc(n), phi(std::size_t(n + 3) * (n + 3) * (n + 3), 0.0) {}
  int D() const { return Nc + 3; }
  double& at(int gx, int gy, int gz) { return phi[(std::size_t(gx) * D() + gy) * D() + gz]; }
};

/** B-spline approximation of (x_k, r_k) on the lattice (Lee et al., eq. 3-5). */
void bsplineApproximation(const std::vector<Eigen::Vector3d>& x, const std::vector<double>& r, DenseLattice& L)
{
  const int D = L.D();
  std::vector<double> delta(L.phi.size(), 0.0), omega(L.phi.size(), 0.0);
  double w[64];
  for (std::size_t k = 0; k < x.size(); ++k) {
    const Eigen::Vector3d& p = x[k];
    const double fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
    if (fx < 0 || fy < 0 || fz < 0 || fx > L.Nc - 1 || fy > L.Nc - 1 || fz > L.Nc - 1)
      continue;
    double bx[4], by[4], bz[4];
    bsplineWeights(p.x() - fx, bx);
    bsplineWeights(p.y() - fy, by);
    bsplineWeights(p.z() - fz, bz);
    double sum2 = 0;
    for (int a = 0, i = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        for (int c = 0; c < 4; ++c, ++i) {
          w[i] = bx[a] * by[b] * bz[c];
          sum2 += w[i] * w[i];
        }
    const double scale = r[k] / sum2;
    // Vertex floor - 1 + a has grid coordinate floor + a.
    const int gx = int(fx), gy = int(fy), gz = int(fz);
    for (int a = 0, i = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        const std::size_t base = (std::size_t(gx + a) * D + (gy + b)) * D + gz;
        for (int c = 0; c < 4; ++c, ++i) {
          const double w2 = w[i] * w[i];
          delta[base + c] += w2 * (w[i] * scale);
          omega[base + c] += w2;
        }
      }
  }
  for (std::size_t i = 0; i < L.phi.size(); ++i)
    L.phi[i] = omega[i] > 0 ? delta[i] / omega[i] : 0.0;
}

double evalDense(const DenseLattice& L, const Eigen::Vector3d& p)
{
  const double fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
  if (fx < 0 || fy < 0 || fz < 0 || fx > L.Nc - 1 || fy > L.Nc - 1 || fz > L.Nc - 1)
    return 0.0;
  double bx[4], by[4], bz[4];
  bsplineWeights(p.x() - fx, bx);
  bsplineWeights(p.y() - fy, by);
  bsplineWeights(p.z() - fz, bz);
  const int D = L.D(), gx = int(fx), gy = int(fy), gz = int(fz);
  double f = 0;
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) {
      const double* col = &L.phi[(std::size_t(gx + a) * D + (gy + b)) * D + gz];
      f += bx[a] * by[b] * (bz[0] * col[0] + bz[1] * col[1] + bz[2] * col[2] + bz[3] * col[3]);
    }
  return f;
}

/** Exact B-spline refinement of a lattice of Nc cells into 2 Nc cells, one axis at a time:
 *  fine 2i = (c[i-1] + 6 c[i] + c[i+1]) / 8, fine 2i+1 = (c[i] + c[i+1]) / 2. */
DenseLattice refine(const DenseLattice& C)
{
  const int Dc = C.D(), Nf = 2 * C.Nc, Df = Nf + 3;
  auto refine1 = [](const double* in, std::size_t in_stride, double* out, std::size_t out_stride, int Nc) {
    // out vertex c' in [-1, 2 Nc + 1] (index c' + 1); in vertex c in [-1, Nc + 1] (index c + 1).
    for (int cf = -1; cf <= 2 * Nc + 1; ++cf) {
      double v;
      if (cf % 2 == 0) {
        const int i = cf / 2;
        v = (in[std::size_t(i) * in_stride] + 6 * in[std::size_t(i + 1) * in_stride] +
             in[std::size_t(i + 2) * in_stride]) /
            8;
      }
      else {
        const int i = (cf - 1) / 2; // cf = 2i + 1, i >= -1
        v = (in[std::size_t(i + 1) * in_stride] + in[std::size_t(i + 2) * in_stride]) / 2;
      }
      out[std::size_t(cf + 1) * out_stride] = v;
    }
  };
  // z, then y, then x.
  std::vector<double> t1(std::size_t(Dc) * Dc * Df), t2(std::size_t(Dc) * Df * Df);
  for (int x = 0; x < Dc; ++x)
    for (int y = 0; y < Dc; ++y)
      refine1(&C.phi[(std::size_t(x) * Dc + y) * Dc], 1, &t1[(std::size_t(x) * Dc + y) * Df], 1, C.Nc);
  for (int x = 0; x < Dc; ++x)
    for (int z = 0; z < Df; ++z)
      refine1(&t1[std::size_t(x) * Dc * Df + z], Df, &t2[std::size_t(x) * Df * Df + z], Df, C.Nc);
  DenseLattice F(Nf);
  for (int y = 0; y < Df; ++y)
    for (int z = 0; z < Df; ++z)
      refine1(&t2[std::size_t(y) * Df + z], std::size_t(Df) * Df, &F.phi[std::size_t(y) * Df + z], std::size_t(Df) * Df,
              C.Nc);
  return F;
}

} // namespace

FitResult fitMultilevel(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& u,
                        const std::vector<Eigen::Vector3f>& normals, const FitOptions& opt)
{
  const auto t0 = StageClock::now();
  std::vector<Constraint> cs;
  makeConstraints(A, u, normals, opt.delta, cs, "fitMultilevel");
  const int N = A.N();
  // Levels N / 2^(L-1), ..., N / 2, N (each must be an integer >= 4 cells).
  int max_levels = 1;
  for (int n = N; n % 2 == 0 && n / 2 >= 4 && max_levels < 4; n /= 2)
    ++max_levels;
  const int levels = opt.mba_levels > 0 ? std::min(opt.mba_levels, max_levels) : max_levels;
  int Nc = N >> (levels - 1);

  std::vector<double> res(cs.size());
  for (std::size_t k = 0; k < cs.size(); ++k)
    res[k] = cs[k].t;
  std::vector<Eigen::Vector3d> x(cs.size());
  DenseLattice psi(Nc);
  for (int l = 0; l < levels; ++l) {
    const double f = double(Nc) / N;
    for (std::size_t k = 0; k < cs.size(); ++k)
      x[k] = cs[k].u * f;
    DenseLattice phi(Nc);
    bsplineApproximation(x, res, phi);
    for (std::size_t k = 0; k < cs.size(); ++k)
      res[k] -= evalDense(phi, x[k]);
    for (std::size_t i = 0; i < psi.phi.size(); ++i)
      psi.phi[i] += phi.phi[i];
    if (l + 1 < levels) {
      psi = refine(psi);
      Nc *= 2;
    }
  }
  FitResult r;
  r.weights.resize(A.size());
  // psi has the same linear layout as A's indices (N cells, z fastest).
  for (std::size_t s = 0; s < A.size(); ++s)
    r.weights[s] = float(psi.phi[A.indices()[s]]);
  r.iterations = levels;
  fitErrors(A, cs, r);
  r.seconds = secondsSince(t0);
  return r;
}

} // namespace hocp
