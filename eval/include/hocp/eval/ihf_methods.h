#pragma once
// The iterative Hough forest as benchmark methods: ihf-k0 (initial registration only),
// ihf (k = 5), ihf+icp and ihf+refine (the pool refined on the depth image, hocp/refine),
// behind the eval::RegistrationMethod interface: an installed user benchmarks the forest
// against a method of their own through the same registry (hocp/eval/method.h).
#include <hocp/eval/method.h>
#include <hocp/registration/ihf_estimator.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace hocp::eval {

/** \brief Where the methods find their forests: loaded ones by object id, else
 *  DIR/obj_XXXXXX.ihf (BOP object id). get() may run on several threads; add() before. */
class ForestSource {
public:
  /** \brief Forests from `dir` (none: only those given with add()). */
  explicit ForestSource(std::string dir = {}) : dir_(std::move(dir)) {}
  /** \brief Uses `model` for object `obj_id` (not read from the folder). */
  void add(int obj_id, std::shared_ptr<const IhfModel> model) { loaded_[obj_id] = std::move(model); }
  /** \brief The forest of obj_id, loaded once.
   *  \throws hocp::Error naming the expected file when there is no forest for obj_id. */
  std::shared_ptr<const IhfModel> get(int obj_id);
  /** \brief The file the forest of obj_id is read from. */
  std::string pathFor(int obj_id) const;

private:
  std::string dir_;
  std::map<int, std::shared_ptr<const IhfModel>> loaded_;
  std::mutex mutex_;
};

/** \brief Registers ihf-k0, ihf, ihf+icp and ihf+refine in the method registry.
 *  `ihf_options` (key=value,... as hocp::setIhfOptions() takes them, the apps'
 *  --ihf-options) are the inference options they share, applied over IhfOptions' defaults,
 *  and for ihf+refine over hocp::refiningIhfOptions() (depth seeds, and the iterations held
 *  back until the refined pool scores low: its pool is refined, so it can judge them), so
 *  that "depth_seeds=0" or "iterate_below=0" there turns them off too (the methods that
 *  do not refine take no iterate_below from `ihf_options`, and refuse one in their name). ihf-k0
 *  sets only its iteration count (0). Settings in a method's name change its own options
 *  ("ihf:verify=0:output_best=0", any key of hocp::setIhfOption) and "forests=DIR" gives
 *  it its own forest folder. \throws hocp::Error naming a bad option. */
void registerIhfMethods(std::shared_ptr<ForestSource> forests, const std::string& ihf_options = "");

} // namespace hocp::eval
