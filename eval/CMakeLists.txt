# eval: BOP dataset I/O, pose-error metrics, PR curves, the baseline methods and the
# forest's own (ihf_methods.h), and the detector as a method (detect_method.h).
hocp_add_module(eval
  SOURCES src/bop.cpp
          src/make_dataset.cpp
          src/metrics.cpp src/targets.cpp src/method.cpp src/report.cpp src/progress.cpp
          src/baselines_common.cpp src/baselines_icp.cpp src/baselines_pcl_ppf.cpp
          src/baselines_cv_ppf.cpp src/baselines_fpfh.cpp src/refine.cpp src/ihf_methods.cpp
          src/detect_method.cpp
  PUBLIC_DEPS HoCP::render HoCP::refine HoCP::registration
  PRIVATE_DEPS HoCP::detection nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
               opencv_imgproc opencv_surface_matching pcl_kdtree pcl_search pcl_features
               pcl_filters pcl_sample_consensus pcl_registration)
