#pragma once
// Compact storage of HoCP training/test patches for the forest's template test.
//
// The split test of method.md section 5 compares a sample S with a template T after a
// depth check that drops S's control points where T has none at a similar relative
// depth. Per-control-point member lists are ~10^4 entries per patch at N = 100, far too
// many for training. A patch is therefore stored on a G x G grid of window cells and 32
// depth slabs (each 1/32 of the window side): per cell, a bit mask of the occupied slabs
// and the sparse (slab, bin, count) histogram of its members. The depth check keeps S's
// members in slabs where T's cell is occupied within eps (G = window side reproduces the
// per-column test up to the slab quantisation; G = 8 is the default), and
// f_Omega = f_S minus the dropped counts. Slabs are fractions of the window, so patches
// cut at different scales, whose windows differ in lattice cells, compare in the same units.
#include <cstdint>
#include <functional>
#include <vector>

namespace hocp::ml {

/** \brief One control point of a patch: offset (a, b, z) from the patch centre vertex in
 *  lattice cells (x, y across the window, z along depth) and its histogram bin. */
struct MemberRef {
  ///@{
  std::int16_t a = 0, b = 0, z = 0; ///< offset from the centre vertex (lattice cells)
  ///@}
  std::uint16_t bin = 0; ///< HoCP histogram bin
};

/** \brief A column of members: offsets (a, b, z0 + k), k = 0 .. len - 1, with bins[k]. */
struct ColumnRun {
  ///@{
  std::int16_t a = 0, b = 0, z0 = 0; ///< offset of the first member (lattice cells)
  ///@}
  std::uint16_t len = 0;               ///< members in the run
  const std::uint16_t* bins = nullptr; ///< len bins, not owned
};

/** \brief A column of members given by place alone: offsets (a, b, z0 + k), k < len; their
 *  bins come from a PatchLayout. */
struct ColumnSpan {
  ///@{
  std::int16_t a = 0, b = 0, z0 = 0; ///< offset of the first member (lattice cells)
  ///@}
  std::uint16_t len = 0; ///< members in the column
};

/** \brief Where the members of a window fall when a member's bin is a function of its
 *  offset alone (HoCP's bin table): for every store cell and depth, the bins of the cell's
 *  columns, each with the set of columns that have it. PatchStore::addColumns() packs a
 *  patch from its columns with it, member by member only to mark the columns present. */
class PatchLayout {
public:
  /** \brief The layout of a bin table.
   *  \param grid the store's cells per window side
   *  \param window the patches' window side (lattice cells)
   *  \param half the table's columns are |a|, |b| <= half
   *  \param half_z the table's depths are |z| <= half_z
   *  \param column_bins column_bins(a, b) points at the bins of column (a, b) at z = 0,
   *         to be indexed with z in [-half_z, half_z]
   *  \throws hocp::Error for a grid outside 1..64 or half sides outside 0..4096 */
  PatchLayout(int grid, int window, int half, int half_z,
              const std::function<const std::uint16_t*(int a, int b)>& column_bins);
  /** \brief False when a cell holds over 64 columns (a grid too coarse for the window):
   *  addColumns() cannot use it. */
  bool usable() const { return usable_; }

private:
  friend class PatchStore;
  int grid_ = 0, window_ = 0, half_ = 0, half_z_ = 0;
  bool usable_ = true;
  int max_bin_ = -1;
  std::vector<std::uint16_t> column_cell_; // by (b + half) * (2 half + 1) + a + half
  std::vector<std::uint64_t> column_bit_;  // the column's bit among its cell's columns
  std::vector<std::uint8_t> slab_;         // by z + half_z
  // The bin groups of (cell, z) are [group_begin_[i], group_begin_[i + 1]), i = cell * Z + z + half_z.
  std::vector<std::uint32_t> group_begin_;
  std::vector<std::uint16_t> group_bin_;
  std::vector<std::uint64_t> group_columns_;
};

/** \brief Compact patches (see the file comment): the forest's training samples, its
 *  templates, and the query patches of inference. */
class PatchStore {
public:
  PatchStore() = default;
  /** \param dims histogram size d; \param grid cells per window side G (1..64). */
  PatchStore(int dims, int grid);

  /** \brief Histogram size d. */
  int dims() const { return dims_; }
  /** \brief Removes every patch and keeps the memory for the next ones. */
  void clear();
  /** \brief Cells per window side G. */
  int grid() const { return grid_; }
  /** \brief Number of patches. */
  std::size_t size() const { return window_.size(); }

  /** \brief Adds a patch with window side `window` (lattice cells) and its members.
   *  \return the patch id. Members outside the window are clamped to its border cells. */
  int add(const MemberRef* members, std::size_t count, int window);
  /** \brief The same from columns of members (what HoCP patches hold): no per-member copy. */
  int addRuns(const ColumnRun* runs, std::size_t count, int window);
  /** \brief The same patch as addRuns() with the layout's bins, several times faster: the
   *  columns only mark where members are, and the layout counts them by bin. A member is a
   *  place, so spans of one column that overlap count their shared places once (HoCP's runs
   *  never overlap).
   *  \throws hocp::Error if the layout is not usable, was built for another grid, or a
   *  column lies outside it. */
  int addColumns(const PatchLayout& layout, const ColumnSpan* columns, std::size_t count);
  /** \brief Copies only what a template needs (histogram, window, cell slab masks):
   *  distance(s, *this, t) reads nothing else of t. ~0.8 kB instead of several kB. */
  int addTemplateOf(const PatchStore& other, int id);
  /** \brief A template from its parts (used by the loader). \return the id. */
  int addTemplate(int window, const std::uint16_t* histogram, const std::uint32_t* slabs);

  /** \brief F(S, T) = || f_Omega(S) - f_T ||_2 with the cell depth check; eps in lattice
   *  cells of T's window. Both stores must have the same dims and grid. */
  float distance(int s, const PatchStore& templates, int t, float eps_cells) const;
  /** \brief The same with T given by its histogram and grownSlabs(): what a caller that
   *  compares many patches with one template uses, to grow T's masks once. */
  float distance(int s, const std::uint16_t* template_histogram, const std::uint32_t* grown_slabs) const;
  /** \brief distance(s, template_histogram, grown_slabs) <= threshold, the split test,
   *  often without reading S's members: the depth check only lowers S's counts, so the
   *  bins where T has more than S bound F from below, and once that bound exceeds the
   *  threshold the answer is known. Exactly the same answer as the comparison. */
  bool distanceAtMost(int s, const std::uint16_t* template_histogram, const std::uint32_t* grown_slabs,
                      float threshold) const;
  /** \brief The slab masks of patch t's grid x grid cells, each grown by eps (lattice cells
   *  of t's window, rounded up to slabs): a member of S in cell c is kept by the depth
   *  check iff its slab is set in out[c]. */
  void grownSlabs(int t, float eps_cells, std::uint32_t* out) const;

  /** \brief Raw histogram counts of a patch (d values). */
  const std::uint16_t* histogram(int id) const { return &hist_[std::size_t(id) * dims_]; }
  /** \brief Window side of a patch (lattice cells). */
  int window(int id) const { return window_[id]; }
  /** \brief Number of members (control points) of a patch. */
  std::size_t memberCount(int id) const;

  // Raw access for persistence.
  /** \brief One of the G x G window cells of a patch. */
  struct Cell {
    std::uint32_t slabs = 0; ///< bit k set: a member in depth slab k
    std::uint32_t begin = 0; ///< first entry
    std::uint16_t count = 0; ///< entries
  };
  /** \brief Members of one cell in one depth slab and one bin. */
  struct Entry {
    std::uint16_t bin = 0; ///< histogram bin
    ///@{
    std::uint8_t slab = 0, count = 0; ///< depth slab (0..kSlabs-1) and member count
    ///@}
  };
  static constexpr int kSlabs = 32; ///< depth slabs per window side
  /** \brief The grid x grid cells of a patch, row by row. */
  const Cell* cells(int id) const { return &cells_[std::size_t(id) * grid_ * grid_]; }
  /** \brief Entries of every patch; Cell::begin and Cell::count index them. */
  const std::vector<Entry>& entries() const { return entries_; }
  /** \brief Adds a patch from its cells and entries, the entries of each cell in slab
   *  order (distance() relies on it); checks every index and the order.
   *  \return false if the data is inconsistent. */
  bool addRaw(int window, const std::vector<Cell>& cells, const std::vector<Entry>& entries);

private:
  /** Appends a checked patch (grid^2 cells); its histogram is the sum of its entries. */
  void append(int window, const Cell* cells, const Entry* entries, std::size_t n_entries);

  int dims_ = 0, grid_ = 0;
  std::vector<std::int32_t> window_;
  std::vector<Cell> cells_;         // grid^2 per patch
  std::vector<Entry> entries_;      // cells point into this
  std::vector<std::uint16_t> hist_; // dims per patch
};

} // namespace hocp::ml
