#include "patches_to_store.h"

#include <algorithm>

namespace hocp::detail {

void refuseUnstorableDescriptor(const HoCPOptions& hocp, const std::string& who)
{
  if (hocp.weighting == HistogramWeighting::AbsWeight)
    throw Error(who + ": the |w|-weighted histogram (weighting = abs_weight) is not supported by the forest's patch "
                      "store, which counts members; use weighting = count, with max_abs_weight to drop members "
                      "(pcl::HoCPEstimation computes |w|-weighted descriptors)");
}

const ml::PatchLayout& PatchPacker::layout(const BinTable& table, int window, int N, int grid)
{
  for (const auto& l : layouts_)
    if (l->window == window && l->N == N && l->grid == grid)
      return l->layout;
  if (layouts_.size() >= 16) // training meets a few window sizes, inference one
    layouts_.erase(layouts_.begin());
  layouts_.push_back(std::make_unique<Layout>(Layout{
      window, N, grid,
      ml::PatchLayout(grid, window, table.half(), table.halfZ(), [&](int a, int b) { return table.bins(a, b); })}));
  return layouts_.back()->layout;
}

void PatchPacker::add(const PatchSet& patches, HoCPExtractor& bins, int N, ml::PatchStore& store, std::vector<int>& ids)
{
  add(patches, 0, patches.n, bins.table(patches.window, N), N, store, ids);
}

void PatchPacker::add(const PatchSet& patches, std::size_t begin, std::size_t end, const BinTable& table, int N,
                      ml::PatchStore& store, std::vector<int>& ids)
{
  ids.assign(end - begin, -1);
  const int w = patches.window;
  if (table.angularOnly()) { // the farthest-member r_max: every patch has its own shells
    for (std::size_t i = begin; i < end; ++i)
      if (patches.valid[i])
        ids[i - begin] = addFarthest(patches, i, table, store);
    return;
  }
  const ml::PatchLayout& by_layout = layout(table, w, N, store.grid());
  for (std::size_t i = begin; i < end; ++i) {
    if (!patches.valid[i])
      continue;
    if (by_layout.usable()) {
      columns_.clear();
      for (std::uint32_t r = patches.run_begin[i]; r < patches.run_begin[i + 1]; ++r) {
        const MemberRun& m = patches.runs[r];
        columns_.push_back({m.a, m.b, m.z0, m.len});
      }
      ids[i - begin] = store.addColumns(by_layout, columns_.data(), columns_.size());
    }
    else { // a grid too coarse for the window: member by member
      runs_.clear();
      for (std::uint32_t r = patches.run_begin[i]; r < patches.run_begin[i + 1]; ++r) {
        const MemberRun& m = patches.runs[r];
        runs_.push_back({m.a, m.b, m.z0, m.len, table.bins(m.a, m.b) + m.z0});
      }
      ids[i - begin] = store.addRuns(runs_.data(), runs_.size(), w);
    }
  }
}

int PatchPacker::addFarthest(const PatchSet& patches, std::size_t i, const BinTable& table, ml::PatchStore& store)
{
  // The patch's shells come from its farthest member; each member's bin is then its shell
  // and the table's angular part, as HoCPExtractor bins it.
  std::int32_t max_r2 = 0;
  std::size_t members = 0;
  for (std::uint32_t r = patches.run_begin[i]; r < patches.run_begin[i + 1]; ++r) {
    const MemberRun& m = patches.runs[r];
    const std::int32_t* r2 = table.r2(m.a, m.b) + m.z0;
    for (int k = 0; k < m.len; ++k)
      max_r2 = std::max(max_r2, r2[k]);
    members += m.len;
  }
  const FarthestShells shells(max_r2, table.split());
  bins_.resize(members); // (runs_ points into it: sized before the first pointer is taken)
  runs_.clear();
  std::size_t at = 0;
  for (std::uint32_t r = patches.run_begin[i]; r < patches.run_begin[i + 1]; ++r) {
    const MemberRun& m = patches.runs[r];
    const std::uint16_t* angular = table.bins(m.a, m.b) + m.z0;
    const std::int32_t* r2 = table.r2(m.a, m.b) + m.z0;
    for (int k = 0; k < m.len; ++k)
      bins_[at + std::size_t(k)] = std::uint16_t(shells.bin(r2[k], angular[k]));
    runs_.push_back({m.a, m.b, m.z0, m.len, bins_.data() + at});
    at += m.len;
  }
  return store.addRuns(runs_.data(), runs_.size(), patches.window);
}

} // namespace hocp::detail
