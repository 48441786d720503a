#include <hocp/ml/patch_store.h>

#include <hocp/render/camera.h>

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
  const int half = window / 2;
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
    const int ca = std::clamp((run.a + half) * G / (window + 1), 0, G - 1);
    const int cb = std::clamp((run.b + half) * G / (window + 1), 0, G - 1);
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
        // Counts above 255 are split over several entries with the same key.
        for (std::uint32_t left = bin_count[bin]; left > 0;) {
          const std::uint32_t part = std::min<std::uint32_t>(left, 255);
          entries.push_back({bin, std::uint8_t(slab), std::uint8_t(part)});
          ++c.count;
          left -= part;
        }
        bin_count[bin] = 0;
      }
    }
    next = c.begin + c.count; // empty cells start where the previous one ended
  }
  addRaw(window, cells, entries);
  return int(window_.size()) - 1;
}

bool PatchStore::addRaw(int window, const std::vector<Cell>& cells, const std::vector<Entry>& entries)
{
  if (window < 1 || cells.size() != std::size_t(grid_) * grid_)
    return false;
  std::vector<std::uint32_t> hist(dims_, 0);
  std::size_t expected_begin = 0;
  for (const Cell& c : cells) {
    if (c.begin != expected_begin || std::size_t(c.begin) + c.count > entries.size())
      return false;
    std::uint32_t slabs = 0;
    for (std::size_t e = c.begin; e < std::size_t(c.begin) + c.count; ++e) {
      if (entries[e].bin >= dims_ || entries[e].slab >= kSlabs)
        return false;
      hist[entries[e].bin] += entries[e].count;
      slabs |= 1u << entries[e].slab;
    }
    if (slabs != c.slabs)
      return false;
    expected_begin += c.count;
  }
  if (expected_begin != entries.size())
    return false;
  const std::uint32_t offset = std::uint32_t(entries_.size());
  for (Cell c : cells) {
    c.begin += offset;
    cells_.push_back(c);
  }
  entries_.insert(entries_.end(), entries.begin(), entries.end());
  for (auto h : hist)
    hist_.push_back(std::uint16_t(std::min<std::uint32_t>(h, 65535)));
  window_.push_back(window);
  return true;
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

float PatchStore::distance(int s, const PatchStore& templates, int t, float eps_cells) const
{
  const int d = dims_;
  // Counts and dropped counts are integers: exact int arithmetic, which also vectorises.
  thread_local std::vector<std::int32_t> diff_buffer;
  diff_buffer.resize(d);
  std::int32_t* diff = diff_buffer.data();
  const std::uint16_t* hs = histogram(s);
  const std::uint16_t* ht = templates.histogram(t);
  for (int k = 0; k < d; ++k)
    diff[k] = std::int32_t(hs[k]) - std::int32_t(ht[k]);
  const Cell* cs = cells(s);
  const Cell* ct = templates.cells(t);
  // eps in slabs of T's window, rounded up.
  const int k = int(std::ceil(eps_cells * kSlabs / float(templates.window_[t]) - 1e-6f));
  const int n_cells = grid_ * grid_;
  const Entry* entries = entries_.data();
  for (int c = 0; c < n_cells; ++c) {
    const Cell& a = cs[c];
    if (a.count == 0)
      continue;
    const std::uint32_t allowed = dilate(ct[c].slabs, k);
    if ((a.slabs & ~allowed) == 0)
      continue; // every member of this cell is explained by T
    // Branch-free: whether an entry is dropped is data-dependent and mispredicts often.
    const std::uint32_t dropped = ~allowed;
    for (std::uint32_t e = a.begin; e < a.begin + a.count; ++e)
      diff[entries[e].bin] -= std::int32_t(entries[e].count & (0u - ((dropped >> entries[e].slab) & 1u)));
  }
  std::int64_t sum = 0;
  for (int k = 0; k < d; ++k)
    sum += std::int64_t(diff[k]) * diff[k];
  return float(std::sqrt(double(sum)));
}

} // namespace hocp::ml
