# HoCP features: the implicit B-spline lattice, scale space, patches, the HoCP histogram
# (plain C++ core) and pcl::HoCPEstimation with its descriptor point types.
hocp_add_module(features
  SOURCES src/ibs.cpp src/ibs_fit.cpp src/hocp.cpp src/hocp_estimation.cpp
  PUBLIC_DEPS HoCP::render Eigen3::Eigen pcl_common pcl_features pcl_kdtree pcl_search
              FLANN::FLANN) # users put HoCPSignature* in pcl::KdTreeFLANN
