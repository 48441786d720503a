# HoCP features: the implicit B-spline lattice, scale space, patches, the HoCP histogram
# (plain C++ core) and pcl::HoCPEstimation with its descriptor point types.
hocp_add_module(features
  SOURCES src/ibs.cpp src/ibs_fit.cpp src/hocp.cpp src/hocp_estimation.cpp
  PUBLIC_DEPS HoCP::core Eigen3::Eigen pcl_common pcl_kdtree pcl_search
              FLANN::FLANN # users put HoCPSignature* in pcl::KdTreeFLANN
  # pcl::Feature is a header template (its headers are pcl_common's include folder);
  # Debian's pcl_features target would link VTK into every user of HoCP::features.
  PRIVATE_DEPS pcl_features)
