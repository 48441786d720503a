# ml: the Hough forest — training samples, split search, trees, leaves, voting, mean shift,
# versioned persistence.
hocp_add_module(ml
  SOURCES src/mean_shift.cpp src/split_quality.cpp
  PUBLIC_DEPS Eigen3::Eigen)
