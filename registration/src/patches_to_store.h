#pragma once
// Turns HoCP patches (features/) into the forest's compact patches (ml/).
#include <hocp/features/hocp.h>
#include <hocp/ml/patch_store.h>

#include <vector>

namespace hocp::detail {

/** \brief Adds every valid patch of `patches` to `store`; ids[i] is the store id of patch i
 *  (-1 for an invalid one). Members take their bins from the extractor's table. */
void addPatchesToStore(const PatchSet& patches, HoCPExtractor& bins, int N, ml::PatchStore& store,
                       std::vector<int>& ids);

} // namespace hocp::detail
