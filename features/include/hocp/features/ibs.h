#pragma once
// Implicit B-spline (IBS) core of HoCP: normalisation into the unit cube (paper eq. 1-2),
// the active control lattice A, evaluation of f and two weight solvers.
// Plain C++ (Eigen, std); no PCL types, so the forest's inner loop stays light.
//
// Conventions (doc/method.md sections 1-2, doc/hocp.md):
//  - input points are camera-frame metres; invalid points are NaN (or z <= 0);
//  - X_N = (X - centre) / (s * alpha) + 0.5, alpha = max extent of the (gated) points over
//    x, y, z; lattice coordinates u = N * X_N; one lattice cell has size 1;
//  - control vertices are the integer points c in {-1 .. N+1}^3; the linear index of c is
//    ((c_x + 1) * (N + 3) + (c_y + 1)) * (N + 3) + (c_z + 1) (z fastest, so the vertices of
//    one (x, y) column are contiguous);
//  - f(u) = sum_c w_c b(u_x - c_x) b(u_y - c_y) b(u_z - c_z), uniform cubic B-spline b;
//    vertices outside A have weight 0.
#include <hocp/core/camera.h>

#include <Eigen/Core>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace hocp {

/** \brief A strided read-only view of xyz float triples (e.g. a pcl::PointCloud<PointXYZ>:
 *  data = &cloud[0].x, stride = sizeof(PointT) / sizeof(float)). Organized when
 *  width * height == count (row-major). */
struct PointsView {
  const float* data = nullptr; ///< x of point 0; not owned
  std::size_t count = 0;       ///< number of points
  std::size_t stride = 3;      ///< in floats
  ///@{
  int width = 0, height = 0; ///< image size of an organized set (0: unorganized)
  ///@}

  PointsView() = default;
  /** \brief n points of s floats each from d; w x h if organized. */
  PointsView(const float* d, std::size_t n, std::size_t s, int w = 0, int h = 0)
      : data(d), count(n), stride(s), width(w), height(h)
  {
  }
  /** \brief View of a vector of Eigen::Vector3f (unorganized unless w, h given). */
  static PointsView of(const std::vector<Eigen::Vector3f>& pts, int w = 0, int h = 0)
  {
    return {pts.empty() ? nullptr : pts[0].data(), pts.size(), 3, w, h};
  }
  /** \brief width x height == count. */
  bool organized() const { return width > 0 && height > 0 && std::size_t(width) * height == count; }
  /** \brief Point i (organized: pixel (i % width, i / width)). */
  Eigen::Vector3f operator[](std::size_t i) const
  {
    const float* p = data + i * stride;
    return {p[0], p[1], p[2]};
  }
  /** \brief Finite and in front of the camera (z > 0). */
  bool valid(std::size_t i) const
  {
    const float* p = data + i * stride;
    return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]) && p[2] > 0.f;
  }
};

/** \brief What the normalisation subtracts before scaling. */
enum class CentreMode {
  Mean,     ///< paper eq. 1: subtract the mean of the points (default)
  BoxMiddle ///< subtract the middle of the bounding box (no point is ever dropped at s >= 1)
};

/** \brief Options of the normalisation (paper eq. 1-2, method.md section 1). */
struct NormalizationOptions {
  int N = 100;                          ///< IBS resolution (lattice cells per unit-cube side), >= 2
  double scale = 1.0;                   ///< s_i (> 0); s > 1 shrinks the object inside the cube
  CentreMode centre = CentreMode::Mean; ///< what is subtracted
  /** Test-time depth gate: keep only points with |z - median(z)| < phi. Needs phi > 0. */
  bool depth_gate = true;
  double phi = 0.0; ///< model diameter in metres (for the depth gate)

  /** \brief Throws hocp::Error naming the bad field. */
  void validate() const;
};

/** \brief The similarity transform of a normalisation: X (metres) <-> u (lattice units). */
struct Normalization {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(); ///< subtracted point (metres)
  double alpha = 1.0;                               ///< max extent of the points (metres)
  double scale = 1.0;                               ///< s_i
  int N = 100;                                      ///< lattice resolution

  double cellSize() const { return scale * alpha / N; } ///< metres per lattice unit
  /** \brief Lattice coordinates of a camera-frame point X (metres). */
  Eigen::Vector3d toLattice(const Eigen::Vector3d& X) const
  {
    return N * ((X - centre) / (scale * alpha) + Eigen::Vector3d::Constant(0.5));
  }
  /** \brief Camera-frame point (metres) of lattice coordinates u. */
  Eigen::Vector3d fromLattice(const Eigen::Vector3d& u) const
  {
    return (u / N - Eigen::Vector3d::Constant(0.5)) * (scale * alpha) + centre;
  }
};

/** \brief The kept points of a crop in lattice coordinates. Reuse one object across calls:
 *  its buffers keep their capacity. */
struct NormalizedCloud {
  Normalization norm;             ///< metres <-> lattice
  std::vector<Eigen::Vector3f> u; ///< lattice coordinates of the kept points, in [0, N)^3
  std::vector<int> source;        ///< index in the input of each kept point
  /** For an organized input: index into u of each input point, -1 if not kept. */
  std::vector<int> kept_of_input;
  std::size_t n_valid = 0;   ///< finite input points
  std::size_t n_gated = 0;   ///< removed by the depth gate
  std::size_t n_dropped = 0; ///< outside [0, 1)^3 after normalisation
  double depth_median = 0;   ///< median z of the valid points (metres)
  /** Extent of the kept points in unit-cube units (1 on the largest axis at s = 1). */
  Eigen::Vector3d extent = Eigen::Vector3d::Zero();
  ///@{
  int width = 0, height = 0; ///< of the input when organized, else 0
  ///@}

  std::vector<float> scratch_; ///< internal (median)
};

/** \brief Normalises the valid points of `points` into the unit cube and the N-lattice.
 *  \throws hocp::Error for bad options, an input with no valid point, no point left after
 *  the depth gate, or a degenerate (zero-extent) crop. */
void normalize(const PointsView& points, const NormalizationOptions& opt, NormalizedCloud& out);

/** \brief Uniform cubic B-spline basis b(t) (support |t| < 2). */
inline double bsplineBasis(double t)
{
  t = t < 0 ? -t : t;
  if (t < 1)
    return (4.0 - 6.0 * t * t + 3.0 * t * t * t) / 6.0;
  if (t < 2) {
    const double a = 2.0 - t;
    return a * a * a / 6.0;
  }
  return 0.0;
}

/** \brief The four basis values b(t + 1), b(t), b(t - 1), b(t - 2) of a point at fractional
 *  offset t in [0, 1) inside its cell, i.e. for the vertices floor(u) - 1 .. floor(u) + 2. */
inline void bsplineWeights(double t, double b[4])
{
  const double t2 = t * t, t3 = t2 * t, s = 1.0 - t;
  b[0] = s * s * s / 6.0;
  b[1] = (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0;
  b[2] = (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0;
  b[3] = t3 / 6.0;
}

/** \brief The active control lattice A: the union of the 4x4x4 vertex neighbourhoods of the
 *  points. Stored as sorted linear indices (slots), a per-(x, y)-column index and a dense
 *  byte grid of (N + 3)^3 cells. Rebuilding reuses every buffer (no allocation after the
 *  first build at a given N). */
class ActiveLattice {
public:
  ActiveLattice() = default;

  /** \brief Builds A from lattice coordinates (each in [0, N)^3; others are ignored). */
  void build(const std::vector<Eigen::Vector3f>& u, int N);
  /** \brief Builds A from explicit vertices (each in [-1, N+1]^3; duplicates are merged).
   *  Used for hand-built configurations. \throws hocp::Error for a vertex out of range. */
  void buildFromVertices(const std::vector<Eigen::Vector3i>& vertices, int N);

  /** \brief The lattice resolution. */
  int N() const { return N_; }
  /** \brief Vertices per side, N + 3 (coordinates -1 .. N + 1). */
  int dim() const { return N_ + 3; }
  /** \brief |A|: number of active vertices (slots). */
  std::size_t size() const { return index_.size(); }
  /** \brief No active vertex. */
  bool empty() const { return index_.empty(); }

  /** \brief Sorted linear indices of the active vertices; slot s has index indices()[s]. */
  const std::vector<std::uint32_t>& indices() const { return index_; }
  /** \brief Linear index of vertex c (see the file comment). */
  std::uint32_t linearIndex(const Eigen::Vector3i& c) const
  {
    const int D = N_ + 3;
    return std::uint32_t(((c.x() + 1) * D + (c.y() + 1)) * D + (c.z() + 1));
  }
  /** \brief The vertex of a slot. */
  Eigen::Vector3i vertex(std::size_t slot) const
  {
    const int D = N_ + 3;
    const std::uint32_t i = index_[slot];
    return {int(i / (D * D)) - 1, int((i / D) % D) - 1, int(i % D) - 1};
  }
  /** \brief c is a control vertex of the lattice: every coordinate in -1 .. N + 1. */
  bool inRange(const Eigen::Vector3i& c) const { return c.minCoeff() >= -1 && c.maxCoeff() <= N_ + 1; }
  /** \brief c is in A. */
  bool contains(const Eigen::Vector3i& c) const { return inRange(c) && grid_[linearIndex(c)] != 0; }
  /** \brief Slot of vertex c, or -1 if c is not in A. */
  long slotOf(const Eigen::Vector3i& c) const;

  /** \brief Slots [columnBegin(x, y), columnBegin(x, y + 1)) hold column (x, y), sorted
   *  by z; x, y are vertex coordinates in [-1, N+1]. */
  std::uint32_t columnBegin(int x, int y) const { return col_begin_[std::size_t(x + 1) * (N_ + 3) + (y + 1)]; }
  /** \brief One past the last slot of column (x, y). */
  std::uint32_t columnEnd(int x, int y) const { return col_begin_[std::size_t(x + 1) * (N_ + 3) + (y + 1) + 1]; }
  /** \brief z vertex coordinate of each slot. */
  const std::vector<std::int16_t>& slotZ() const { return z_; }
  /** \brief A maximal run of consecutive z in one column: vertices (x, y, z0 .. z1), slots
   *  slot0 .. slot0 + z1 - z0. */
  struct Run {
    ///@{
    std::int16_t z0, z1; ///< first and last z of the run
    ///@}
    std::uint32_t slot0; ///< slot of (x, y, z0)
  };
  /** \brief Runs of column (x, y): [runBegin(x, y), runBegin(x, y + 1)) in runs(), by z. */
  std::uint32_t runBegin(int x, int y) const { return run_begin_[std::size_t(x + 1) * (N_ + 3) + (y + 1)]; }
  /** \brief One past the last run of column (x, y). */
  std::uint32_t runEnd(int x, int y) const { return run_begin_[std::size_t(x + 1) * (N_ + 3) + (y + 1) + 1]; }
  /** \brief Every run, column by column. */
  const std::vector<Run>& runs() const { return runs_; }
  /** \brief Smallest and largest y of a non-empty column in row x (ymin > ymax if none). */
  int rowMinY(int x) const { return row_y_[2 * std::size_t(x + 1)]; }
  /** \brief See rowMinY(). */
  int rowMaxY(int x) const { return row_y_[2 * std::size_t(x + 1) + 1]; }
  /** \brief Raw run index: entry (x + 1) (N + 3) + (y + 1) is runBegin(x, y). */
  const std::uint32_t* runBeginTable() const { return run_begin_.data(); }

private:
  void finish(const Eigen::Vector3i& lo, const Eigen::Vector3i& hi);
  void reset(int N);

  int N_ = 0;
  std::vector<std::uint8_t> grid_;
  std::vector<std::uint32_t> index_;
  std::vector<std::int16_t> z_;
  std::vector<Run> runs_;
  std::vector<std::uint32_t> run_begin_;
  std::vector<int> row_y_;
  std::vector<std::uint32_t> col_begin_;
  Eigen::Vector3i lo_{0, 0, 0}, hi_{-1, -1, -1}; ///< marked region (grid coordinates)
};

/** \brief f at lattice coordinates u with the weights of A's slots (vertices outside A
 *  count as weight 0). */
double evaluateIBS(const ActiveLattice& A, const std::vector<float>& weights, const Eigen::Vector3d& u);

/** \brief True if all 64 vertices that influence u are in A (f is fully supported there). */
bool fullySupported(const ActiveLattice& A, const Eigen::Vector3d& u);

/** \brief Unit normals of the kept points from the organized input (central differences of
 *  the neighbouring pixels, one-sided at holes), oriented towards the sensor (the origin).
 *  A point without a usable neighbourhood gets a zero normal.
 *  \throws hocp::Error if the input is not organized. */
void estimateOrganizedNormals(const PointsView& points, const NormalizedCloud& cloud,
                              std::vector<Eigen::Vector3f>& normals);

/** \brief Options of the weight solvers (method.md section 2). */
struct FitOptions {
  double delta = 1.0;        ///< offset of the +/- constraint points along the normal (cells)
  double lambda = 1.0;       ///< thin-plate weight (least squares only)
  double tolerance = 1e-6;   ///< LSCG relative tolerance
  int max_iterations = 2000; ///< LSCG iteration cap
  int mba_levels = 0;        ///< multilevel: number of levels (0 = as many as N allows, <= 4)
  /** Least squares only: initial guess (weights per slot), e.g. the multilevel result. */
  const std::vector<float>* initial_guess = nullptr;
};

/** \brief Result of a weight fit. Errors are in lattice cells. */
struct FitResult {
  std::vector<float> weights;  ///< one per slot of A
  double rms_error = 0;        ///< RMS of f - t over all constraint points
  double surface_rms = 0;      ///< RMS of f at the data points (target 0)
  std::size_t constraints = 0; ///< constraint points: 3 per finite point with a normal, else 1
  int iterations = 0;          ///< LSCG iterations (least squares) or levels (multilevel)
  double solver_error = 0;     ///< LSCG's estimated relative error
  double seconds = 0;          ///< wall clock of the fit
};

/** \brief Least-squares fit of the weights (method.md section 2): the "3L" constraints
 *  (u_p -> 0, u_p +/- delta n_p -> +/- delta) and a discrete thin-plate term on A, solved as
 *  the stacked sparse rectangular system with Eigen::LeastSquaresConjugateGradient (no
 *  normal equations). normals: one per point (zero = no off-surface constraints), any
 *  length (normalised here). f > 0 on the side the normals point to (the sensor side).
 *  \throws hocp::Error if A is empty or the sizes differ. */
FitResult fitLeastSquares(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& u,
                          const std::vector<Eigen::Vector3f>& normals, const FitOptions& opt = {});

/** \brief Multilevel B-spline approximation (Lee, Wolberg, Shin, TVCG 1997) of the same
 *  3L constraints: B-spline approximation on lattices of N / 2^k cells, coarse to fine, each
 *  level fitting the residual of the previous ones, merged by B-spline refinement into the
 *  N-lattice. Linear in the number of points. */
FitResult fitMultilevel(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& u,
                        const std::vector<Eigen::Vector3f>& normals, const FitOptions& opt = {});

/** \brief Points of the zero set of f: where f changes sign along a lattice edge between
 *  two vertices at which f is fully supported (both ends), linearly interpolated. Lattice
 *  coordinates. */
std::vector<Eigen::Vector3f> extractZeroSet(const ActiveLattice& A, const std::vector<float>& weights);

} // namespace hocp
