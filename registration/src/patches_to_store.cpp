#include "patches_to_store.h"

namespace hocp::detail {

void addPatchesToStore(const PatchSet& patches, HoCPExtractor& bins, int N, ml::PatchStore& store,
                       std::vector<int>& ids)
{
  ids.assign(patches.n, -1);
  const int w = patches.window;
  const BinTable& table = bins.table(w, N);
  std::vector<ml::ColumnRun> runs;
  for (std::size_t i = 0; i < patches.n; ++i) {
    if (!patches.valid[i])
      continue;
    runs.clear();
    for (std::uint32_t r = patches.run_begin[i]; r < patches.run_begin[i + 1]; ++r) {
      const MemberRun& m = patches.runs[r];
      runs.push_back({m.a, m.b, m.z0, m.len, table.bins(m.a, m.b) + m.z0});
    }
    ids[i] = store.addRuns(runs.data(), runs.size(), w);
  }
}

} // namespace hocp::detail
