#pragma once
// Where an object may be, from the depth image alone (issue 19): the dominant planes
// (the table, walls) removed with PCL's organized multi-plane segmentation, the rest split
// into connected components by PCL's organized connected-component segmentation, and each
// component's box a proposal; a component larger than an object gets windows of the
// object's size too, for objects that touch each other. PCL stays in the .cpp.
#include <hocp/core/camera.h>

#include <vector>

namespace hocp {

/** \brief Options of proposeRegions() (metres, pixels). */
struct ProposalOptions {
  int min_plane_pixels = 6000; ///< a plane with fewer inliers is not removed
  /// Normals within this angle belong to one plane. 5: at 3 degrees the table of 3 of the
  /// 51 LM-O tune frames went unfound (Kinect-model noise), at 5 none did.
  double plane_angle_deg = 5;
  double plane_distance = 0.02; ///< plane inlier distance (PCL's relative threshold, per metre of depth)
  double plane_margin = 0.008;  ///< every point this close to a removed plane goes too (its edges, what stands on it)
  double neighbour_distance = 0.01; ///< neighbouring pixels farther apart (3D) start another region
  int min_region_pixels = 150;      ///< smaller regions are dropped (sensor noise, far specks)
  /// Larger regions (a fraction of the image) are a surface the plane segmentation missed
  /// (a wall, a table seen at a grazing angle), not objects: no proposal is made in them.
  double max_region_fraction = 0.25;
  double max_depth = 2.5; ///< points farther than this are ignored
  /// A region wider or taller than this many of an object's projected diameters gets
  /// windows of that object's size (stride half a window) besides its own box.
  double window_above = 1.3;
  double window_stride = 0.5; ///< of the window's side
  double box_margin = 0.08;   ///< each proposal box grows by this fraction per side
};

/** \brief One proposal: a box, and where it came from. */
struct Proposal {
  Box box;             ///< in the image, clipped
  int region = 0;      ///< the connected component (1-based index into Regions::boxes)
  int window_for = -1; ///< a window sized for object index window_for; -1: the region's own box
  double depth = 0;    ///< median depth of its region's pixels (metres)
  int pixels = 0;      ///< region pixels in the box
  /// What was left of the region once the instances found in it were taken out
  /// (Detector's later rounds).
  bool remainder = false;
};

/** \brief The segmentation behind the proposals. */
struct Regions {
  /// Per pixel: 0 no depth (or too far), kPlane a removed plane, else the region (1-based).
  Image<int> labels;
  std::vector<Box> boxes;           ///< of each region (index region - 1)
  std::vector<int> pixels;          ///< of each region
  std::vector<double> depths;       ///< median depth of each region (metres)
  int planes = 0;                   ///< planes removed
  static constexpr int kPlane = -1; ///< label of a removed plane's pixels
};

/** \brief The planes and regions of `depth` (metres, 0 = none). Never throws for bad data:
 *  an image of another size than K, or without depth, gives no regions. */
Regions segmentRegions(const DepthImage& depth, const Intrinsics& K, const ProposalOptions& options = {});

/** \brief Proposals from the regions: every region's box, and for each object diameter
 *  (metres) whose projected size at the region's depth is smaller than the region by
 *  window_above, windows of that size over the region. Ordered by region, then windows. */
std::vector<Proposal> proposeBoxes(const Regions& regions, const Intrinsics& K, const std::vector<double>& diameters,
                                   const ProposalOptions& options = {});

} // namespace hocp
