#pragma once
// Patches and the Histogram of Control Points (method.md section 3). Plain C++ core: the
// forest's inner loop calls HoCPExtractor::compute with reused buffers (no allocation per
// patch; the bin of every integer offset is precomputed once per window size).
#include <hocp/features/ibs.h>

#include <Eigen/Core>

#include <cstdint>
#include <deque>
#include <limits>
#include <string>
#include <vector>

namespace hocp {

/** \brief d = h_r * h_theta * h_phi. */
struct HistogramSplit {
  ///@{
  int h_r = 4, h_theta = 8, h_phi = 8; ///< radial shells, polar and azimuthal sectors
  ///@}
  /** \brief d = h_r h_theta h_phi. */
  int dim() const { return h_r * h_theta * h_phi; }
  /** \brief 128 -> 4 x 4 x 8, 256 -> 4 x 8 x 8, 512 -> 4 x 8 x 16.
   *  \throws hocp::Error for any other d. */
  static HistogramSplit forDimension(int d);
};

/** \brief How the window side w follows the scale. */
enum class WindowMode {
  PaperLiteral, ///< w = round(g N max(ext_x, ext_y)): the same physical part at every scale
  Fixed         ///< w = round(g N) at every scale
};
/** \brief Which members of the window's columns a patch keeps. */
enum class DepthRange {
  Cube,  ///< members with |dz| <= w / 2 (default)
  Column ///< the whole depth column of the window
};
/** \brief The outer radius of the log-polar shells. */
enum class RMaxMode {
  Fixed,         ///< r_max = w / sqrt(2), larger r in the last shell (default)
  FarthestMember ///< paper: r_max = distance of the farthest member of the patch
};
/** \brief What a member adds to its bin. */
enum class HistogramWeighting {
  Count,    ///< raw counts of control points (default; needs no weights)
  AbsWeight ///< sum of |w_c| (needs weights from a solver)
};

/** \brief Which solver fits the IBS weights when the descriptor needs them. */
enum class WeightSolver {
  Multilevel,  ///< fitMultilevel(): fast, linear in the points (default)
  LeastSquares ///< fitLeastSquares(): the exact 3L + thin-plate fit, ~50x slower
};

/** \brief The name of a descriptor choice, as the .ihf header, hocp_train's flags and
 *  setIhfOption() all spell it: window "fixed" / "paper", depth range "cube" / "column",
 *  r_max "fixed" / "farthest", weighting "count" / "abs_weight", solver "multilevel" /
 *  "least_squares". One table of names per choice, in hocp.cpp. */
const char* choiceName(WindowMode v);
/** \copydoc choiceName(WindowMode) */
const char* choiceName(DepthRange v);
/** \copydoc choiceName(WindowMode) */
const char* choiceName(RMaxMode v);
/** \copydoc choiceName(WindowMode) */
const char* choiceName(HistogramWeighting v);
/** \copydoc choiceName(WindowMode) */
const char* choiceName(WeightSolver v);
/** \brief The choice of type E (one of the enums above) that `name` names: its
 *  choiceName(), or an older spelling ("fast" / "exact" for the solver).
 *  \throws hocp::Error "<what> is '<name>', not one of <the names>". */
template <typename E>
E choiceNamed(const std::string& name, const std::string& what);
/** \brief The names choiceNamed<E>() takes, older spellings last, joined by `separator`. */
template <typename E>
std::string choiceNames(const std::string& separator = ", ");

/** \brief Options of the patches and the histogram. */
struct HoCPOptions {
  double g = 0.5;                                           ///< patch size relative to the normalised extent, in (0, 1]
  int d = 256;                                              ///< 128, 256 or 512
  WindowMode window = WindowMode::PaperLiteral;             ///< window side rule
  DepthRange depth_range = DepthRange::Cube;                ///< members kept along depth
  RMaxMode r_max = RMaxMode::Fixed;                         ///< outer shell radius rule
  HistogramWeighting weighting = HistogramWeighting::Count; ///< bin increments
  /** Members with |w| above this are left out (needs weights; inf = keep all). */
  float max_abs_weight = std::numeric_limits<float>::infinity();
  /** Solver of the weights, used only when needsWeights(). */
  WeightSolver solver = WeightSolver::Multilevel;
  /** Keep the member list of every patch (as column runs) for the depth check. */
  bool keep_members = true;

  /** \brief Throws hocp::Error naming the bad field. */
  void validate() const;
  /** \brief True if the histogram needs IBS weights (|w| weighting or a threshold). */
  bool needsWeights() const
  {
    return weighting == HistogramWeighting::AbsWeight || max_abs_weight < std::numeric_limits<float>::infinity();
  }
};

/** \brief Window side w (lattice units) for a cloud of normalised extent `extent`. */
int windowSize(const HoCPOptions& opt, int N, const Eigen::Vector3d& extent);

/** \brief Radii of the fixed mode: r_max = w / sqrt(2), r_min = max(1, r_max / 16). */
void hocpRadii(int w, double& r_min, double& r_max);

/** \brief Reference bin of an integer offset v = c - c0 (method.md section 3):
 *  t_r = clamp(floor(h_r ln(max(r, r_min) / r_min) / ln(r_max / r_min)), 0, h_r - 1),
 *  t_theta = clamp(floor(h_theta (1 + v_z / r) / 2), 0, h_theta - 1),
 *  t_phi = floor(h_phi (atan2(v_y, v_x) + pi) / (2 pi)) mod h_phi; r = 0 -> (0, h_theta/2, 0);
 *  bin = (t_r h_theta + t_theta) h_phi + t_phi. If r_max <= r_min every offset is in shell 0. */
int hocpBin(const Eigen::Vector3i& v, double r_min, double r_max, const HistogramSplit& split);

/** \brief Precomputed bins of every integer offset of a window: (2 half + 1)^2 columns by
 *  (2 half_z + 1) depths. In the fixed r_max mode it holds full bins; for the farthest-member
 *  mode it holds the angular part (t_theta h_phi + t_phi) and r^2. */
class BinTable {
public:
  /** \brief Fills the table with the bins of `split` for columns |a|, |b| <= half and
   *  depths |dz| <= half_z of a window of side w (which sets the radii); angular_only
   *  stores the farthest-member layout (angular part and r^2) instead of full bins.
   *  \throws hocp::Error if the window is too large for the packed segments. */
  void build(int half, int half_z, const HistogramSplit& split, bool angular_only, int w);
  /** \brief Half side of the table's columns. */
  int half() const { return half_; }
  /** \brief Half extent along depth. */
  int halfZ() const { return half_z_; }
  /** \brief Built for the farthest-member r_max: bins() holds the angular part and r2()
   *  the squared offsets; FarthestShells gives a member's full bin. */
  bool angularOnly() const { return !r2_.empty(); }
  /** \brief The histogram split the table was built for. */
  const HistogramSplit& split() const { return split_; }
  /** \brief Pointer to the entries of column (a, b) at dz = 0 (index with dz in
   *  [-half_z, half_z]). */
  const std::uint16_t* bins(int a, int b) const { return &bin_[columnOffset(a, b)]; }
  /** \brief Squared offset lengths of column (a, b) at dz = 0 (angular_only tables). */
  const std::int32_t* r2(int a, int b) const { return &r2_[columnOffset(a, b)]; }
  /** \brief For each dz of column (a, b), its segment (the maximal dz range of one bin)
   *  packed in 32 bits: bin (bits 0-9), hi - dz (bits 10-20), dz - lo (bits 21-31). Index
   *  with dz in [-half_z, half_z]. */
  const std::uint32_t* segmentAt(int a, int b) const { return &seg_at_[columnOffset(a, b)]; }
  /** \brief Raw table: column (a, b) is at ((a + half)(2 half + 1) + (b + half))(2 half_z + 1). */
  const std::uint32_t* segmentTable() const { return seg_at_.data(); }
  /** \brief The bin of a segmentAt() entry. */
  static int segmentBin(std::uint32_t e) { return int(e & 0x3FFu); }
  /** \brief hi - dz of a segmentAt() entry: depths left in the segment above dz. */
  static int segmentForward(std::uint32_t e) { return int((e >> 10) & 0x7FFu); }
  /** \brief dz - lo of a segmentAt() entry: depths of the segment below dz. */
  static int segmentBack(std::uint32_t e) { return int(e >> 21); }

private:
  std::size_t columnOffset(int a, int b) const
  {
    return (std::size_t(a + half_) * (2 * half_ + 1) + (b + half_)) * (2 * half_z_ + 1) + half_z_;
  }
  int half_ = 0, half_z_ = 0;
  HistogramSplit split_;
  std::vector<std::uint16_t> bin_;
  std::vector<std::int32_t> r2_;
  std::vector<std::uint32_t> seg_at_;
};

/** \brief The log-polar shells of the farthest-member r_max (the paper's rule) for a patch
 *  whose farthest member lies at squared offset max_r2 (lattice cells): r_max its distance,
 *  r_min = max(1, r_max / 16), shell k from r_min (r_max / r_min)^(k / h_r). The one rule
 *  for the descriptor (HoCPExtractor) and the forest's patch store (its packer). */
class FarthestShells {
public:
  /** \brief The shells of a patch with farthest squared offset max_r2 under `split`. */
  FarthestShells(std::int32_t max_r2, const HistogramSplit& split);
  /** \brief The full bin of a member at squared offset r2 whose angular bin (a BinTable
   *  built angular-only) is `angular`; r = 0 stays in shell 0. */
  int bin(std::int32_t r2, int angular) const
  {
    if (r2 == 0)
      return angular;
    int tr = 0;
    while (tr + 1 < h_r_ && double(r2) >= t2_[tr + 1])
      ++tr;
    return tr * shell_stride_ + angular;
  }

private:
  double t2_[16] = {}; // squared radius where shell k starts, k = 1 .. h_r - 1
  int h_r_ = 1, shell_stride_ = 1;
};

/** \brief A run of members of one window column: the vertices c0 + (a, b, z0 + k),
 *  k = 0 .. len - 1, all in A, with slots slot0 + k (the slots of one column are
 *  consecutive in z). */
struct MemberRun {
  ///@{
  std::int16_t a, b, z0; ///< column offset from c0 and first depth (lattice cells)
  ///@}
  std::uint16_t len;   ///< members in the run
  std::uint32_t slot0; ///< slot in A of the first member
};

/** \brief Descriptors of a set of patches (reusable buffers). */
struct PatchSet {
  int d = 0;                               ///< histogram dimension
  int window = 0;                          ///< w (lattice units)
  std::size_t n = 0;                       ///< number of patches
  std::vector<Eigen::Vector3i> centre;     ///< c0: the centre snapped to the nearest vertex
  std::vector<std::uint8_t> valid;         ///< 0: invalid centre (NaN histogram, no members)
  std::vector<std::uint32_t> member_count; ///< members of each patch
  /** Members of patch i (only with keep_members): runs [run_begin[i], run_begin[i+1]),
   *  ordered by column (a, then b), then by z. */
  std::vector<std::uint32_t> run_begin;
  std::vector<MemberRun> runs;   ///< see run_begin
  std::vector<float> histograms; ///< n x d, row-major

  /** \brief The d bins of patch i. */
  const float* histogram(std::size_t i) const { return histograms.data() + i * d; }
  /** \brief Sum of the bins of patch i. */
  float mass(std::size_t i) const;
  /** \brief Calls fn(a, b, z, slot) for every member of patch i (needs keep_members). */
  template <typename Fn>
  void forEachMember(std::size_t i, Fn&& fn) const
  {
    for (std::uint32_t r = run_begin[i]; r < run_begin[i + 1]; ++r)
      for (int k = 0; k < runs[r].len; ++k)
        fn(int(runs[r].a), int(runs[r].b), int(runs[r].z0) + k, runs[r].slot0 + std::uint32_t(k));
  }
};

/** \brief Computes the patches and their HoCP. Keeps one bin table per window size. */
class HoCPExtractor {
public:
  /** \brief \throws hocp::Error if the options are invalid. */
  explicit HoCPExtractor(const HoCPOptions& opt = {});
  /** \brief The current options. */
  const HoCPOptions& options() const { return opt_; }
  /** \brief Changes the options (clears the bin tables). \throws hocp::Error if invalid. */
  void setOptions(const HoCPOptions& opt);

  /** \brief One patch per centre (lattice coordinates; a non-finite centre is invalid:
   *  NaN histogram). The centre is snapped to the nearest vertex c0; the members are the
   *  vertices of A with |c - c0|_x,y <= w / 2 and (Cube) |c_z - c0_z| <= w / 2.
   *  A valid patch with no member has an all-zero histogram. weights (per slot of A) are
   *  needed for AbsWeight and for max_abs_weight.
   *  \throws hocp::Error if w < 0 or the weights are needed but missing / of wrong size. */
  void compute(const ActiveLattice& A, const std::vector<Eigen::Vector3f>& centres, int w, PatchSet& out,
               const std::vector<float>* weights = nullptr);

  /** \brief The bin table of window size w at resolution N (built on first use, cached). */
  const BinTable& table(int w, int N);

private:
  HoCPOptions opt_;
  HistogramSplit split_;
  struct Entry {
    int w, N;
    BinTable table;
  };
  std::deque<Entry> cache_; ///< references stay valid while entries are added; at most 32
  struct Pending {
    std::uint16_t bin;
    std::int32_t r2;
    float inc;
  };
  std::vector<Pending> pending_;    ///< farthest-member mode scratch
  std::vector<std::uint32_t> hist_; ///< integer counts of the plain path
};

/** \brief Input indices of the kept points of an organized cloud on the stride grid
 *  (x % stride == 0 and y % stride == 0). \throws hocp::Error if not organized or stride < 1. */
void centresByStride(const NormalizedCloud& cloud, int stride, std::vector<int>& pixels);

/** \brief Lattice coordinates of the given input points (NaN where the point was not kept
 *  or the index is out of range). */
void centresOfInputs(const NormalizedCloud& cloud, const std::vector<int>& inputs,
                     std::vector<Eigen::Vector3f>& centres);

/** \brief The whole descriptor path in one reusable object: normalise -> active lattice ->
 *  patches -> HoCP. The default (count) histogram solves no weights; when
 *  hocp.needsWeights() the weights are fitted with hocp.solver on every crop, which needs
 *  an organized input (for the normals). */
class HoCPComputer {
public:
  NormalizationOptions normalization; ///< N, scale, centring and depth gate
  HoCPOptions hocp;                   ///< patch size, d and the histogram

  /** \brief Patches centred at the given input indices (pixels of an organized crop, or
   *  point indices of an unorganized one). = prepare + computePrepared. */
  void compute(const PointsView& points, const std::vector<int>& centre_inputs);
  /** \brief Patches on the stride grid of the organized crop's kept points. */
  void computeStride(const PointsView& points, int stride);

  /** \brief Step 1: normalise the crop (throws hocp::Error for bad options / data). */
  void prepare(const PointsView& points);
  /** \brief Step 2: active lattice and patches of the prepared crop. */
  void computePrepared(const std::vector<int>& centre_inputs);
  /** \brief Step 2 with the centres given as camera-frame points (metres) instead of
   *  input indices, e.g. the points of another cloud than the prepared one (PCL's search
   *  surface). A centre that normalize() would not have kept (not finite, removed by the
   *  depth gate, outside the unit cube) gets an invalid patch. centreInputs() is -1 for
   *  each. */
  void computePreparedAt(const std::vector<Eigen::Vector3f>& centre_points);

  /** \brief The normalised crop of the last prepare(). */
  const NormalizedCloud& cloud() const { return cloud_; }
  /** \brief The active lattice of the last computePrepared(). */
  const ActiveLattice& lattice() const { return lattice_; }
  /** \brief The patches and their descriptors. */
  const PatchSet& patches() const { return patches_; }
  /** \brief Input index of each patch centre. */
  const std::vector<int>& centreInputs() const { return inputs_; }
  /** \brief Window side w of the last patches (lattice cells). */
  int window() const { return patches_.window; }
  /** \brief The extractor, with the bin tables of every window size seen so far. */
  HoCPExtractor& extractor() { return extractor_; }
  /** \brief The last weight fit (empty unless hocp.needsWeights()). */
  const FitResult& fit() const { return fit_; }

private:
  NormalizedCloud cloud_;
  ActiveLattice lattice_;
  PatchSet patches_;
  HoCPExtractor extractor_;
  std::vector<int> inputs_;
  std::vector<Eigen::Vector3f> centres_;
  std::vector<Eigen::Vector3f> normals_; // of the kept points, only when weights are needed
  FitResult fit_;

  void describeCentres(); // lattice, weights and patches at centres_
};

} // namespace hocp
