# eval: BOP dataset I/O, pose-error metrics, PR curves, the baseline methods.
hocp_add_module(eval
  SOURCES src/bop.cpp
  PUBLIC_DEPS HoCP::render
  PRIVATE_DEPS nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs)
