#pragma once
// Training an iterative Hough forest from rendered views of a mesh or of a point-cloud
// model (method.md section 4, doc/cloud_models.md).
#include <hocp/registration/ihf_model.h>

#include <functional>
#include <memory>
#include <string>

namespace hocp {

/** \brief Training progress: a stage with counts. "views": views rendered of `total`;
 *  "trees": training samples that reached a leaf, summed over the trees, of `total`. */
using IhfProgress =
    std::function<void(const std::string& stage, std::size_t done, std::size_t total, const std::string& detail)>;

/** \brief What trainIhf() did. */
struct IhfTrainingStats {
  ///@{
  std::size_t views = 0, patches = 0; ///< views rendered and patches sampled
  ///@}
  std::size_t cluttered_views = 0;    ///< cluttered copies that showed the object
  std::size_t background_patches = 0; ///< of the patches, those labelled background
  double mean_hidden = 0;             ///< mean share of the silhouette hidden by clutter in front
  ///@{
  double seconds_views = 0, seconds_trees = 0; ///< wall clock of the two stages
  ///@}
};

/** \brief Renders the views, samples patches with labels and trains the forest.
 *  \throws hocp::Error for a mesh without faces, a mesh whose size says it is in the wrong unit
 *  (checkModelSize(): over 5 m or under 5 mm across), bad options, or no usable patches. */
std::shared_ptr<IhfModel> trainIhf(const Mesh& mesh, const IhfTrainingOptions& options,
                                   const IhfProgress& progress = {}, IhfTrainingStats* stats = nullptr);

/** \brief The same from a point-cloud model (e.g. a scan, loadPointCloudModel()): views are
 *  rendered with CloudRenderer, and the model keeps the cloud so that inference renders
 *  its hypotheses the same way. For a partial scan, restrict the views with
 *  IhfTrainingOptions::view_cone_axis / view_cone_deg to the scanned side.
 *  \throws hocp::Error for too few or non-finite points, a cloud whose size says it
 *  is in the wrong unit (checkModelSize()), bad options, an empty view
 *  cone, or no usable patches. */
std::shared_ptr<IhfModel> trainIhf(const PointCloudModel& cloud, const IhfTrainingOptions& options,
                                   const IhfProgress& progress = {}, IhfTrainingStats* stats = nullptr);

} // namespace hocp
