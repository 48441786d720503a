#pragma once
// Turns HoCP patches (features/) into the forest's compact patches (ml/).
#include <hocp/features/hocp.h>
#include <hocp/ml/patch_store.h>

#include <memory>
#include <string>
#include <vector>

namespace hocp::detail {

/** \brief Throws, naming the option, for a descriptor the forest's patch store cannot hold:
 *  the store counts members (PatchPacker), so the |w|-weighted histogram would be trained
 *  and voted on as another descriptor than the one the .ihf header records. The weight
 *  threshold (max_abs_weight) only drops members, and the farthest-member r_max only sets
 *  each patch's bins (PatchPacker bins its members with the patch's own shells): the store
 *  holds both.
 *  \param who the message's subject ("IHF training", "forest 'x.ihf'") */
void refuseUnstorableDescriptor(const HoCPOptions& hocp, const std::string& who);

/** \brief Packs HoCP patches into a PatchStore. With the fixed r_max a member's bin is a
 *  function of its offset (the extractor's bin table), so the packer keeps one
 *  ml::PatchLayout per window size and packs a patch from its columns alone
 *  (PatchStore::addColumns); with the farthest-member r_max it bins each member with the
 *  patch's own shells (FarthestShells) and packs its runs. One packer serves one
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
  /** Packs patch i of a farthest-member extractor (an angular-only table), member by member. */
  int addFarthest(const PatchSet& patches, std::size_t i, const BinTable& table, ml::PatchStore& store);

  std::vector<std::unique_ptr<Layout>> layouts_;
  std::vector<ml::ColumnSpan> columns_;
  std::vector<ml::ColumnRun> runs_;
  std::vector<std::uint16_t> bins_; // the farthest-member bins of one patch
};

} // namespace hocp::detail
