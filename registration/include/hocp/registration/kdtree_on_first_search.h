#pragma once
// A pcl::search::KdTree that builds its index on the first search instead of in
// setInputCloud(). pcl::Registration::align() gives the target to its tree every time the
// target changes (70-100 ms for a 640 x 480 cloud); our registrations never search the
// target, so the tree is only built if the user asks for getFitnessScore() (which searches
// it), also through a pcl::Registration pointer.
#include <pcl/search/kdtree.h>

namespace hocp::detail {

/** \brief pcl::search::KdTree built on first use (see the file comment). */
template <typename PointT>
class KdTreeOnFirstSearch : public pcl::search::KdTree<PointT> {
public:
  using Base = pcl::search::KdTree<PointT>; ///< the tree it is
  using Base::nearestKSearch;
  using Base::radiusSearch;
  using typename Base::IndicesConstPtr;
  using typename Base::PointCloudConstPtr;

  /** \brief Keeps the cloud; the index is built by the first search. */
  void setInputCloud(const PointCloudConstPtr& cloud, const IndicesConstPtr& indices = IndicesConstPtr()) override
  {
    pcl::search::Search<PointT>::setInputCloud(cloud, indices); // stores only
    built_ = false;
  }
  /** \brief Whether the index has been built since the last setInputCloud(). */
  bool built() const { return built_; }

  /** \brief As pcl::search::KdTree, after building the index if needed. */
  int nearestKSearch(const PointT& point, int k, pcl::Indices& k_indices,
                     std::vector<float>& k_sqr_distances) const override
  {
    build();
    return Base::nearestKSearch(point, k, k_indices, k_sqr_distances);
  }
  /** \brief As pcl::search::KdTree, after building the index if needed. */
  int radiusSearch(const PointT& point, double radius, pcl::Indices& k_indices, std::vector<float>& k_sqr_distances,
                   unsigned int max_nn = 0) const override
  {
    build();
    return Base::radiusSearch(point, radius, k_indices, k_sqr_distances, max_nn);
  }

private:
  void build() const
  {
    if (built_ || !this->input_)
      return;
    // (setInputCloud is not const; a search that builds is still a search.)
    const_cast<KdTreeOnFirstSearch*>(this)->Base::setInputCloud(this->input_, this->indices_);
    built_ = true;
  }
  mutable bool built_ = false;
};

} // namespace hocp::detail
