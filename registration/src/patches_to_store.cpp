#include "patches_to_store.h"

namespace hocp::detail {

void addPatchesToStore(const PatchSet& patches, HoCPExtractor& bins, int N, ml::PatchStore& store,
                       std::vector<int>& ids)
{
  ids.assign(patches.n, -1);
  const int w = patches.window;
  const BinTable& table = bins.table(w, N);
  std::vector<ml::MemberRef> refs;
  for (std::size_t i = 0; i < patches.n; ++i) {
    if (!patches.valid[i])
      continue;
    refs.clear();
    patches.forEachMember(i, [&](int a, int b, int z, std::uint32_t) {
      refs.push_back({std::int16_t(a), std::int16_t(b), std::int16_t(z), table.bins(a, b)[z]});
    });
    ids[i] = store.add(refs.data(), refs.size(), w);
  }
}

} // namespace hocp::detail
