# registration: the iterative Hough forest — training from rendered views, initial
# registration by voting, iterative clutter removal — and its pcl::Registration wrapper.
hocp_add_module(registration
  SOURCES src/patches_to_store.cpp src/training.cpp src/training_fields.cpp src/model_io.cpp src/inference.cpp
          src/options.cpp
          src/ihf_registration.cpp src/cluttered_views.cpp
  PUBLIC_DEPS HoCP::features HoCP::ml HoCP::render HoCP::refine pcl_registration pcl_kdtree pcl_search
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
