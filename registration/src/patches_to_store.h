#pragma once
// Turns HoCP patches (features/) into the forest's compact patches (ml/).
#include <hocp/features/hocp.h>
#include <hocp/ml/patch_store.h>

#include <memory>
#include <string>
#include <vector>

namespace hocp::detail {

/** \brief Throws, naming the option, for a descriptor the forest's patch store cannot hold:
 *  the store bins a member by its offset alone and counts it (PatchPacker), so the
 *  farthest-member r_max (every patch's own shells) and the |w|-weighted histogram would be
 *  trained and voted on as another descriptor than the one the .ihf header records. The
 *  weight threshold (max_abs_weight) only drops members: the store holds it.
 *  \param who the message's subject ("IHF training", "forest 'x.ihf'") */
void refuseUnstorableDescriptor(const HoCPOptions& hocp, const std::string& who);

/** \brief Packs HoCP patches into a PatchStore. A member's bin is a function of its offset
 *  (the extractor's bin table), so the packer keeps one ml::PatchLayout per window size and
 *  packs a patch from its columns alone (PatchStore::addColumns). One packer serves one
 *  extractor configuration (the HoCP options of one model). */
class PatchPacker {
public:
  /** \brief Adds every valid patch of `patches` to `store`; ids[i] is the store id of patch i
   *  (-1 for an invalid one). */
  void add(const PatchSet& patches, HoCPExtractor& bins, int N, ml::PatchStore& store, std::vector<int>& ids);
  /** \brief The same for patches [begin, end) with the table the extractor made for them
   *  (bins.table(patches.window, N)): ids[i - begin] is patch i's id. Reads nothing shared
   *  but its arguments, so packers on other threads may pack other ranges. */
  void add(const PatchSet& patches, std::size_t begin, std::size_t end, const BinTable& table, int N,
           ml::PatchStore& store, std::vector<int>& ids);

private:
  struct Layout {
    int window, N, grid;
    ml::PatchLayout layout;
  };
  const ml::PatchLayout& layout(const BinTable& table, int window, int N, int grid);

  std::vector<std::unique_ptr<Layout>> layouts_;
  std::vector<ml::ColumnSpan> columns_;
  std::vector<ml::ColumnRun> runs_;
};

} // namespace hocp::detail
