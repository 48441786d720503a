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

int PatchStore::add(const MemberRef* members, std::size_t count, int window)
{
  if (window < 1)
    window = 1;
  const int G = grid_;
  const int half = window / 2;
  // Key every member by (cell, slab, bin), sort, and run-length the keys: no per-patch
  // maps, one buffer reused across calls.
  thread_local std::vector<std::uint64_t> keys;
  keys.clear();
  keys.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const MemberRef& m = members[k];
    if (m.bin >= dims_)
      throw Error("PatchStore: member bin " + std::to_string(m.bin) + " >= d = " + std::to_string(dims_));
    const int ca = std::clamp((m.a + half) * G / (window + 1), 0, G - 1);
    const int cb = std::clamp((m.b + half) * G / (window + 1), 0, G - 1);
    const std::uint64_t cell = std::uint64_t(cb * G + ca);
    keys.push_back((cell << 21) | (std::uint64_t(slabOf(m.z, window)) << 16) | m.bin);
  }
  // Keys are bin (16 bits), slab (5) and cell (up to 12 for G = 64): 9-bit LSD radix
  // passes over the used bits (3 for G <= 8) beat std::sort on the ~10^4 members of a
  // patch at N = 100.
  {
    int key_bits = 21;
    while ((1 << (key_bits - 21)) < G * G)
      ++key_bits;
    thread_local std::vector<std::uint64_t> tmp;
    tmp.resize(keys.size());
    std::uint64_t* src = keys.data();
    std::uint64_t* dst = tmp.data();
    for (int shift = 0; shift < key_bits; shift += 9) {
      std::uint32_t count[513] = {0};
      for (std::size_t k = 0; k < keys.size(); ++k)
        ++count[((src[k] >> shift) & 511u) + 1];
      for (int b = 0; b < 512; ++b)
        count[b + 1] += count[b];
      for (std::size_t k = 0; k < keys.size(); ++k)
        dst[count[(src[k] >> shift) & 511u]++] = src[k];
      std::swap(src, dst);
    }
    if (src != keys.data())
      std::copy(src, src + keys.size(), keys.data());
  }
  thread_local std::vector<Cell> cells;
  thread_local std::vector<Entry> entries;
  cells.assign(std::size_t(G) * G, Cell{});
  entries.clear();
  for (std::size_t k = 0; k < keys.size();) {
    std::size_t e = k;
    while (e < keys.size() && keys[e] == keys[k])
      ++e;
    const std::uint32_t cell = std::uint32_t(keys[k] >> 21), slab = std::uint32_t(keys[k] >> 16) & 31u,
                        bin = std::uint32_t(keys[k]) & 0xFFFFu;
    Cell& c = cells[cell];
    if (c.count == 0)
      c.begin = std::uint32_t(entries.size());
    c.slabs |= 1u << slab;
    // Counts above 255 are split over several entries with the same key.
    for (std::size_t left = e - k; left > 0;) {
      const std::size_t part = std::min<std::size_t>(left, 255);
      entries.push_back({std::uint16_t(bin), std::uint8_t(slab), std::uint8_t(part)});
      ++c.count;
      left -= part;
    }
    k = e;
  }
  // Empty cells start where the previous cell ended (addRaw checks contiguity).
  std::uint32_t next = 0;
  for (Cell& c : cells) {
    if (c.count == 0)
      c.begin = next;
    next = c.begin + c.count;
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
  thread_local std::vector<float> diff;
  diff.resize(d);
  const std::uint16_t* hs = histogram(s);
  const std::uint16_t* ht = templates.histogram(t);
  for (int k = 0; k < d; ++k)
    diff[k] = float(hs[k]) - float(ht[k]);
  const Cell* cs = cells(s);
  const Cell* ct = templates.cells(t);
  // eps in slabs of T's window, rounded up.
  const int k = int(std::ceil(eps_cells * kSlabs / float(templates.window_[t]) - 1e-6f));
  const int n_cells = grid_ * grid_;
  for (int c = 0; c < n_cells; ++c) {
    const Cell& a = cs[c];
    if (a.count == 0)
      continue;
    const std::uint32_t allowed = dilate(ct[c].slabs, k);
    if ((a.slabs & ~allowed) == 0)
      continue; // every member of this cell is explained by T
    for (std::uint32_t e = a.begin; e < a.begin + a.count; ++e)
      if (!((allowed >> entries_[e].slab) & 1u))
        diff[entries_[e].bin] -= float(entries_[e].count);
  }
  double sum = 0;
  for (int k = 0; k < d; ++k)
    sum += double(diff[k]) * diff[k];
  return float(std::sqrt(sum));
}

} // namespace hocp::ml
