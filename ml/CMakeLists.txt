# ml: the Hough forest — compact patches, split search, trees, leaves, voting (mean
# shift), versioned persistence.
hocp_add_module(ml
  SOURCES src/mean_shift.cpp src/split_quality.cpp src/patch_store.cpp src/hough_forest.cpp src/forest_io.cpp
  PUBLIC_DEPS Eigen3::Eigen HoCP::core Threads::Threads)
# The mean shift's vote loops are float reductions: -fopenmp-simd lets them vectorise
# (the simd pragmas only; no OpenMP runtime).
set_source_files_properties(src/mean_shift.cpp PROPERTIES COMPILE_OPTIONS "-fopenmp-simd")
