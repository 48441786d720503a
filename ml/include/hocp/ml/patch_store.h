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
  /** \brief Copies only what a template needs (histogram, window, cell slab masks):
   *  distance(s, *this, t) reads nothing else of t. ~0.8 kB instead of several kB. */
  int addTemplateOf(const PatchStore& other, int id);
  /** \brief A template from its parts (used by the loader). \return the id. */
  int addTemplate(int window, const std::uint16_t* histogram, const std::uint32_t* slabs);

  /** \brief F(S, T) = || f_Omega(S) - f_T ||_2 with the cell depth check; eps in lattice
   *  cells of T's window. Both stores must have the same dims and grid. */
  float distance(int s, const PatchStore& templates, int t, float eps_cells) const;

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
    std::uint16_t bin = 0;  ///< histogram bin
    ///@{
    std::uint8_t slab = 0, count = 0; ///< depth slab (0..kSlabs-1) and member count
    ///@}
  };
  static constexpr int kSlabs = 32; ///< depth slabs per window side
  /** \brief The grid x grid cells of a patch, row by row. */
  const Cell* cells(int id) const { return &cells_[std::size_t(id) * grid_ * grid_]; }
  /** \brief Entries of every patch; Cell::begin and Cell::count index them. */
  const std::vector<Entry>& entries() const { return entries_; }
  /** \brief Rebuilds a patch from stored cells and entries (used by the loader; checks
   *  every index). \return false if the data is inconsistent. */
  bool addRaw(int window, const std::vector<Cell>& cells, const std::vector<Entry>& entries);

private:
  int dims_ = 0, grid_ = 0;
  std::vector<std::int32_t> window_;
  std::vector<Cell> cells_;        // grid^2 per patch
  std::vector<Entry> entries_;     // cells point into this
  std::vector<std::uint16_t> hist_; // dims per patch
};

} // namespace hocp::ml
