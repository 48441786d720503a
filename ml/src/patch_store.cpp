#include <hocp/ml/patch_store.h>

#include <hocp/core/camera.h>

#include <algorithm>
#include <cmath>

namespace hocp::ml {

namespace {
// Depth slab of a member at relative depth z (lattice cells) in a window of side w:
// slabs cover [-w/2, w/2] in 32 equal parts.
inline int slabOf(int z, int window)
{
  const int s = int(std::floor((double(z) / window + 0.5) * PatchStore::kSlabs));
  return std::clamp(s, 0, PatchStore::kSlabs - 1);
}
// The cell (along one axis) of a column at offset a in a window of side `window`: members
// outside the window are clamped to its border cells.
inline int cellAlong(int a, int window, int grid)
{
  return std::clamp((a + window / 2) * grid / (window + 1), 0, grid - 1);
}
// Counts above 255 are split over several entries with the same (bin, slab) key:
// push(part) is called for each part, in order.
template <typename Push>
inline void splitCount(std::uint32_t count, Push&& push)
{
  for (; count > 0;) {
    const std::uint32_t part = std::min<std::uint32_t>(count, 255);
    push(std::uint8_t(part));
    count -= part;
  }
}
// F from its square, rounded the one way distance() and distanceAtMost() both use (the
// split test's exactness rests on it).
inline float rootOf(std::uint64_t squared) { return float(std::sqrt(double(squared))); }
// Set bits of x. Without a -m flag x86-64 has no popcnt instruction and the builtin is a
// library call; this is a handful of inline operations.
inline std::uint32_t popcount(std::uint64_t x)
{
  x -= (x >> 1) & 0x5555555555555555ull;
  x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
  x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0Full;
  return std::uint32_t((x * 0x0101010101010101ull) >> 56);
}
// Occupancy grown by k slabs either way.
inline std::uint32_t dilate(std::uint32_t m, int k)
{
  if (k >= 31) // every slab is within reach (and shifting a 32-bit mask by >= 32 is undefined)
    return m ? ~0u : 0u;
  std::uint32_t out = m;
  for (int i = 1; i <= k; ++i)
    out |= (m << i) | (m >> i);
  return out;
}
} // namespace

PatchStore::PatchStore(int dims, int grid) : dims_(dims), grid_(grid)
{
  if (dims < 1 || dims > 65535 || grid < 1 || grid > 64)
    throw Error("PatchStore: dims must be 1..65535 and grid 1..64");
}

void PatchStore::clear()
{
  window_.clear();
  cells_.clear();
  entries_.clear();
  hist_.clear();
}

int PatchStore::add(const MemberRef* members, std::size_t count, int window)
{
  thread_local std::vector<ColumnRun> runs;
  runs.resize(count);
  for (std::size_t k = 0; k < count; ++k)
    runs[k] = {members[k].a, members[k].b, members[k].z, 1, &members[k].bin};
  return addRuns(runs.data(), runs.size(), window);
}

int PatchStore::addRuns(const ColumnRun* runs, std::size_t n_runs, int window)
{
  if (window < 1)
    window = 1;
  const int G = grid_;
  // Bucket the members by (cell, slab) with a counting sort, then count bins within each
  // bucket: two passes over the ~10^4 members of a patch at N = 100 and no comparison
  // sort. Entry order inside a cell does not matter to distance().
  const std::size_t n_buckets = std::size_t(G) * G * kSlabs;
  thread_local std::vector<std::uint32_t> bucket_of, start, bin_count, fill;
  thread_local std::vector<std::uint16_t> bins_in, bins_sorted, touched;
  thread_local std::vector<std::uint8_t> slab_of_z; // slab by z + window, same formula as slabOf
  slab_of_z.resize(2 * std::size_t(window) + 1);
  for (int z = -window; z <= window; ++z)
    slab_of_z[std::size_t(z + window)] = std::uint8_t(slabOf(z, window));
  std::size_t count = 0;
  for (std::size_t r = 0; r < n_runs; ++r)
    count += runs[r].len;
  bucket_of.resize(count);
  bins_in.resize(count);
  start.assign(n_buckets + 1, 0);
  // Raw pointers: the thread_local vectors would otherwise be re-read in the loops.
  std::uint32_t* bucket = bucket_of.data();
  std::uint16_t* bin_of = bins_in.data();
  std::uint32_t* first = start.data();
  const std::uint8_t* slab_table = slab_of_z.data();
  std::size_t k_out = 0;
  for (std::size_t r = 0; r < n_runs; ++r) {
    const ColumnRun& run = runs[r];
    const int ca = cellAlong(run.a, window, G);
    const int cb = cellAlong(run.b, window, G);
    const std::uint32_t cell_base = std::uint32_t((cb * G + ca) * kSlabs);
    for (int k = 0; k < run.len; ++k, ++k_out) {
      const std::uint16_t bin = run.bins[k];
      if (bin >= dims_)
        throw Error("PatchStore: member bin " + std::to_string(bin) + " >= d = " + std::to_string(dims_));
      const int z = run.z0 + k;
      const int slab = z < -window ? 0 : z > window ? kSlabs - 1 : slab_table[z + window];
      const std::uint32_t b = cell_base + std::uint32_t(slab);
      bucket[k_out] = b;
      bin_of[k_out] = bin;
      ++first[b + 1];
    }
  }
  for (std::size_t b = 0; b < n_buckets; ++b)
    first[b + 1] += first[b];
  bins_sorted.resize(count);
  fill.assign(start.begin(), start.end() - 1);
  {
    std::uint32_t* pos = fill.data();
    std::uint16_t* sorted = bins_sorted.data();
    for (std::size_t k = 0; k < count; ++k)
      sorted[pos[bucket[k]]++] = bin_of[k];
  }
  thread_local std::vector<Cell> cells;
  thread_local std::vector<Entry> entries;
  cells.assign(std::size_t(G) * G, Cell{});
  entries.clear();
  bin_count.assign(std::size_t(dims_), 0);
  std::uint32_t next = 0;
  for (std::size_t cell = 0; cell < cells.size(); ++cell) {
    Cell& c = cells[cell];
    c.begin = next;
    for (int slab = 0; slab < kSlabs; ++slab) {
      const std::size_t b = cell * kSlabs + std::size_t(slab);
      if (start[b] == start[b + 1])
        continue;
      c.slabs |= 1u << slab;
      touched.clear();
      std::uint32_t* counts = bin_count.data();
      const std::uint16_t* sorted = bins_sorted.data();
      for (std::uint32_t k = first[b]; k < first[b + 1]; ++k)
        if (counts[sorted[k]]++ == 0)
          touched.push_back(sorted[k]);
      for (std::uint16_t bin : touched) {
        splitCount(bin_count[bin], [&](std::uint8_t part) {
          entries.push_back({bin, std::uint8_t(slab), part});
          ++c.count;
        });
        bin_count[bin] = 0;
      }
    }
    next = c.begin + c.count; // empty cells start where the previous one ended
  }
  append(window, cells.data(), entries.data(), entries.size());
  return int(window_.size()) - 1;
}

PatchLayout::PatchLayout(int grid, int window, int half, int half_z,
                         const std::function<const std::uint16_t*(int a, int b)>& column_bins)
    : grid_(grid), window_(std::max(1, window)), half_(half), half_z_(half_z)
{
  if (grid < 1 || grid > 64 || half < 0 || half_z < 0 || half > 4096 || half_z > 4096)
    throw Error("PatchLayout: grid must be 1..64 and the half sides 0..4096");
  const int G = grid_, side = 2 * half_ + 1, Z = 2 * half_z_ + 1;
  // Each column's cell, as addRuns() finds it, and its bit among the cell's columns.
  std::vector<std::vector<int>> columns_of(std::size_t(G) * G);
  column_cell_.resize(std::size_t(side) * side);
  column_bit_.resize(std::size_t(side) * side);
  for (int b = -half_; b <= half_; ++b)
    for (int a = -half_; a <= half_; ++a) {
      const int ca = cellAlong(a, window_, G);
      const int cb = cellAlong(b, window_, G);
      const std::size_t column = std::size_t(b + half_) * side + std::size_t(a + half_);
      auto& in_cell = columns_of[std::size_t(cb * G + ca)];
      column_cell_[column] = std::uint16_t(cb * G + ca);
      column_bit_[column] = in_cell.size() < 64 ? 1ull << in_cell.size() : 0;
      in_cell.push_back(int(column));
    }
  for (const auto& in_cell : columns_of)
    usable_ = usable_ && in_cell.size() <= 64;
  slab_.resize(std::size_t(Z));
  for (int z = -half_z_; z <= half_z_; ++z)
    slab_[std::size_t(z + half_z_)] = std::uint8_t(slabOf(z, window_));
  if (!usable_)
    return;
  std::vector<const std::uint16_t*> bins_of(column_cell_.size());
  for (int b = -half_; b <= half_; ++b)
    for (int a = -half_; a <= half_; ++a)
      bins_of[std::size_t(b + half_) * side + std::size_t(a + half_)] = column_bins(a, b);
  group_begin_.assign(std::size_t(G) * G * Z + 1, 0);
  for (std::size_t cell = 0; cell < columns_of.size(); ++cell)
    for (int z = -half_z_; z <= half_z_; ++z) {
      const std::size_t first = group_bin_.size();
      for (int column : columns_of[cell]) {
        const std::uint16_t bin = bins_of[std::size_t(column)][z];
        max_bin_ = std::max(max_bin_, int(bin));
        std::size_t g = first;
        while (g < group_bin_.size() && group_bin_[g] != bin)
          ++g;
        if (g == group_bin_.size()) {
          group_bin_.push_back(bin);
          group_columns_.push_back(0);
        }
        group_columns_[g] |= column_bit_[std::size_t(column)];
      }
      group_begin_[cell * Z + std::size_t(z + half_z_) + 1] = std::uint32_t(group_bin_.size());
    }
}

int PatchStore::addColumns(const PatchLayout& L, const ColumnSpan* columns, std::size_t n_columns)
{
  if (!L.usable_ || L.grid_ != grid_)
    throw Error("PatchStore::addColumns: the layout is for grid " + std::to_string(L.grid_) +
                (L.usable_ ? "" : " and unusable") + ", the store has grid " + std::to_string(grid_));
  if (L.max_bin_ >= dims_)
    throw Error("PatchStore: member bin " + std::to_string(L.max_bin_) + " >= d = " + std::to_string(dims_));
  const int side = 2 * L.half_ + 1, Z = 2 * L.half_z_ + 1;
  std::size_t members = 0;
  for (std::size_t i = 0; i < n_columns; ++i) {
    const ColumnSpan& col = columns[i];
    members += col.len;
    if (std::abs(col.a) > L.half_ || std::abs(col.b) > L.half_ || col.z0 < -L.half_z_ ||
        col.z0 + col.len - 1 > L.half_z_)
      throw Error("PatchStore::addColumns: column (" + std::to_string(col.a) + ", " + std::to_string(col.b) + ") z " +
                  std::to_string(col.z0) + " + " + std::to_string(col.len) + " lies outside the layout (half " +
                  std::to_string(L.half_) + ", depth " + std::to_string(L.half_z_) + ")");
  }
  const std::size_t n_cells = std::size_t(grid_) * grid_;
  // occupied[cell * Z + z + half_z]: the cell's columns with a member at depth z. All zero
  // between calls: the cells below clear what they read.
  thread_local std::vector<std::uint64_t> occupied;
  thread_local std::vector<int> z_lo, z_hi;
  if (occupied.size() < n_cells * std::size_t(Z))
    occupied.assign(n_cells * std::size_t(Z), 0);
  z_lo.assign(n_cells, Z);
  z_hi.assign(n_cells, -1);
  for (std::size_t i = 0; i < n_columns; ++i) {
    const ColumnSpan& col = columns[i];
    const std::size_t column = std::size_t(col.b + L.half_) * side + std::size_t(col.a + L.half_);
    const std::size_t cell = L.column_cell_[column];
    const std::uint64_t bit = L.column_bit_[column];
    const int z0 = col.z0 + L.half_z_;
    std::uint64_t* o = &occupied[cell * Z + std::size_t(z0)];
    for (int k = 0; k < col.len; ++k)
      o[k] |= bit;
    if (col.len > 0) {
      z_lo[cell] = std::min(z_lo[cell], z0);
      z_hi[cell] = std::max(z_hi[cell], z0 + col.len - 1);
    }
  }
  // Every entry holds at least one member: the members bound the entries, and the bins of
  // one slab. Raw pointers into buffers of that size keep the loops free of vector bookkeeping.
  thread_local std::vector<Cell> cells;
  thread_local std::vector<Entry> entries;
  thread_local std::vector<std::uint16_t> slab_bins;
  thread_local std::vector<std::uint32_t> slab_counts;
  cells.assign(n_cells, Cell{});
  if (entries.size() < members) { // only grows: no per-patch zero fill
    entries.resize(members);
    slab_bins.resize(members);
    slab_counts.resize(members);
  }
  Entry* out = entries.data();
  std::uint16_t* bins = slab_bins.data();
  std::uint32_t* counts = slab_counts.data();
  for (std::size_t cell = 0; cell < n_cells; ++cell) {
    Cell& c = cells[cell];
    c.begin = std::uint32_t(out - entries.data());
    int slab = -1;
    std::size_t n_bins = 0; // of the current slab
    const auto flush = [&] {
      for (std::size_t j = 0; j < n_bins; ++j)
        splitCount(counts[j], [&](std::uint8_t part) { *out++ = {bins[j], std::uint8_t(slab), part}; });
      if (n_bins)
        c.slabs |= 1u << slab;
      n_bins = 0;
    };
    for (int z = z_lo[cell]; z <= z_hi[cell]; ++z) {
      std::uint64_t& o = occupied[cell * Z + std::size_t(z)];
      if (!o)
        continue;
      const std::uint64_t present = o;
      o = 0;
      if (L.slab_[std::size_t(z)] != slab) {
        flush();
        slab = L.slab_[std::size_t(z)];
      }
      const std::size_t key = cell * Z + std::size_t(z);
      for (std::uint32_t g = L.group_begin_[key]; g < L.group_begin_[key + 1]; ++g) {
        const std::uint32_t n = popcount(present & L.group_columns_[g]);
        if (n == 0)
          continue;
        const std::uint16_t bin = L.group_bin_[g];
        std::size_t j = 0;
        while (j < n_bins && bins[j] != bin)
          ++j;
        if (j == n_bins) {
          bins[n_bins] = bin;
          counts[n_bins++] = n;
        }
        else {
          counts[j] += n;
        }
      }
    }
    flush();
    c.count = std::uint16_t(std::uint32_t(out - entries.data()) - c.begin);
  }
  append(L.window_, cells.data(), entries.data(), std::size_t(out - entries.data()));
  return int(window_.size()) - 1;
}

bool PatchStore::addRaw(int window, const std::vector<Cell>& cells, const std::vector<Entry>& entries)
{
  if (window < 1 || cells.size() != std::size_t(grid_) * grid_)
    return false;
  std::size_t expected_begin = 0;
  for (const Cell& c : cells) {
    if (c.begin != expected_begin || std::size_t(c.begin) + c.count > entries.size())
      return false;
    std::uint32_t slabs = 0;
    for (std::size_t e = c.begin; e < std::size_t(c.begin) + c.count; ++e) {
      if (entries[e].bin >= dims_ || entries[e].slab >= kSlabs)
        return false;
      if (e > c.begin && entries[e].slab < entries[e - 1].slab)
        return false;
      slabs |= 1u << entries[e].slab;
    }
    if (slabs != c.slabs)
      return false;
    expected_begin += c.count;
  }
  if (expected_begin != entries.size())
    return false;
  append(window, cells.data(), entries.data(), entries.size());
  return true;
}

void PatchStore::append(int window, const Cell* cells, const Entry* entries, std::size_t n_entries)
{
  const std::uint32_t offset = std::uint32_t(entries_.size());
  const std::size_t first_cell = cells_.size();
  cells_.insert(cells_.end(), cells, cells + std::size_t(grid_) * grid_);
  for (std::size_t k = first_cell; k < cells_.size(); ++k)
    cells_[k].begin += offset;
  entries_.insert(entries_.end(), entries, entries + n_entries);
  const std::size_t first_bin = hist_.size();
  hist_.resize(first_bin + std::size_t(dims_), 0);
  thread_local std::vector<std::uint32_t> sums;
  sums.assign(std::size_t(dims_), 0);
  for (std::size_t e = 0; e < n_entries; ++e)
    sums[entries[e].bin] += entries[e].count;
  for (int k = 0; k < dims_; ++k)
    hist_[first_bin + std::size_t(k)] = std::uint16_t(std::min<std::uint32_t>(sums[std::size_t(k)], 65535));
  window_.push_back(window);
}

int PatchStore::addTemplateOf(const PatchStore& other, int id)
{
  if (other.dims_ != dims_ || other.grid_ != grid_)
    throw Error("PatchStore::addTemplateOf: stores differ in d or grid");
  std::vector<std::uint32_t> slabs(std::size_t(grid_) * grid_);
  const Cell* c = other.cells(id);
  for (std::size_t k = 0; k < slabs.size(); ++k)
    slabs[k] = c[k].slabs;
  return addTemplate(other.window_[id], other.histogram(id), slabs.data());
}

int PatchStore::addTemplate(int window, const std::uint16_t* histogram, const std::uint32_t* slabs)
{
  const std::uint32_t begin = std::uint32_t(entries_.size());
  for (int k = 0; k < grid_ * grid_; ++k) {
    Cell c;
    c.slabs = slabs[k];
    c.begin = begin;
    c.count = 0; // a template keeps no entries
    cells_.push_back(c);
  }
  hist_.insert(hist_.end(), histogram, histogram + dims_);
  window_.push_back(std::max(1, window));
  return int(window_.size()) - 1;
}

std::size_t PatchStore::memberCount(int id) const
{
  std::size_t n = 0;
  const std::uint16_t* h = histogram(id);
  for (int k = 0; k < dims_; ++k)
    n += h[k];
  return n;
}

void PatchStore::grownSlabs(int t, float eps_cells, std::uint32_t* out) const
{
  // eps in slabs of t's window, rounded up.
  const int k = int(std::ceil(eps_cells * kSlabs / float(window_[t]) - 1e-6f));
  const Cell* c = cells(t);
  for (int i = 0; i < grid_ * grid_; ++i)
    out[i] = dilate(c[i].slabs, k);
}

float PatchStore::distance(int s, const PatchStore& templates, int t, float eps_cells) const
{
  thread_local std::vector<std::uint32_t> grown;
  grown.resize(std::size_t(grid_) * grid_);
  templates.grownSlabs(t, eps_cells, grown.data());
  return distance(s, templates.histogram(t), grown.data());
}

namespace {
// || f_Omega(S) - f_T ||^2 from diff = f_S - f_T: the members of S that T's grown masks
// do not allow are taken out of diff, then diff is summed.
std::uint64_t squaredDistance(std::int32_t* diff, int d, const PatchStore::Cell* cs, const std::uint32_t* grown,
                              int n_cells, const PatchStore::Entry* entries)
{
  constexpr int kSlabs = PatchStore::kSlabs;
  for (int c = 0; c < n_cells; ++c) {
    const PatchStore::Cell& a = cs[c];
    const std::uint32_t allowed = grown[c];
    if ((a.slabs & ~allowed) == 0)
      continue; // every member of this cell is explained by T (or it has none)
    const PatchStore::Entry* e = entries + a.begin;
    const PatchStore::Entry* end = e + a.count;
    // A cell's entries are in slab order. T's allowed slabs are mostly one interval
    // [lo, hi] (a surface seen through the cell): then the dropped members are a prefix
    // (slabs below lo) and a suffix (above hi) of the entries, and only those are read.
    const int lo = allowed ? __builtin_ctz(allowed) : kSlabs;
    const int hi = allowed ? 31 - __builtin_clz(allowed) : -1;
    const std::uint32_t interval = allowed ? (~0u >> (31 - hi)) & (~0u << lo) : 0u;
    if (allowed == interval) {
      for (; e < end && e->slab < lo; ++e)
        diff[e->bin] -= e->count;
      for (; end > e && end[-1].slab > hi; --end)
        diff[end[-1].bin] -= end[-1].count;
      continue;
    }
    // Holes in T's mask: test every entry, branch-free (whether one is dropped is
    // data-dependent and would mispredict often).
    const std::uint32_t dropped = ~allowed;
    for (; e < end; ++e)
      diff[e->bin] -= std::int32_t(e->count & (0u - ((dropped >> e->slab) & 1u)));
  }
  // Counts are 16-bit, so |diff| <= 65535 and its square, taken modulo 2^32 as unsigned
  // arithmetic does, is exact: the loop vectorises. (Only a bin of over 65535 members, whose
  // count the store already clamps, could reach further.)
  std::uint64_t sum = 0;
  for (int k = 0; k < d; ++k) {
    const std::uint32_t u = std::uint32_t(diff[k]);
    sum += u * u;
  }
  return sum;
}
} // namespace

float PatchStore::distance(int s, const std::uint16_t* ht, const std::uint32_t* grown) const
{
  const int d = dims_;
  // Counts and dropped counts are integers: exact int arithmetic, which also vectorises.
  thread_local std::vector<std::int32_t> diff_buffer;
  diff_buffer.resize(d);
  std::int32_t* diff = diff_buffer.data();
  const std::uint16_t* hs = histogram(s);
  for (int k = 0; k < d; ++k)
    diff[k] = std::int32_t(hs[k]) - std::int32_t(ht[k]);
  return rootOf(squaredDistance(diff, d, cells(s), grown, grid_ * grid_, entries_.data()));
}

bool PatchStore::distanceAtMost(int s, const std::uint16_t* ht, const std::uint32_t* grown, float threshold) const
{
  const int d = dims_;
  thread_local std::vector<std::int32_t> diff_buffer;
  diff_buffer.resize(d);
  std::int32_t* diff = diff_buffer.data();
  const std::uint16_t* hs = histogram(s);
  // Where T has more than S, dropping members of S only widens the gap: the sum of those
  // squares is a lower bound of F^2. The same rounding as distance() (rootOf) keeps the
  // answer exact.
  std::uint64_t bound = 0;
  for (int k = 0; k < d; ++k) {
    const std::int32_t v = std::int32_t(hs[k]) - std::int32_t(ht[k]);
    diff[k] = v;
    const std::uint32_t below = std::uint32_t(std::max(-v, 0)); // <= 65535: its square fits
    bound += below * below;
  }
  if (rootOf(bound) > threshold)
    return false;
  return rootOf(squaredDistance(diff, d, cells(s), grown, grid_ * grid_, entries_.data())) <= threshold;
}

} // namespace hocp::ml
