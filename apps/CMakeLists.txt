# Command-line apps; each lands in build/bin.
# The --camera and --gt readers, shared by the apps that take a user's scene.
add_library(hocp_app_inputs STATIC inputs.cpp)
target_link_libraries(hocp_app_inputs PUBLIC HoCP::render PRIVATE nlohmann_json::nlohmann_json hocp_build_flags)

# Pose overlays shared by hocp_register, hocp_compare and hocp_bench.
add_library(hocp_app_overlay STATIC overlay.cpp)
target_link_libraries(hocp_app_overlay PUBLIC HoCP::render PRIVATE
                      opencv_core opencv_imgproc opencv_imgcodecs hocp_build_flags)

add_executable(hocp_demo hocp_demo.cpp)
target_link_libraries(hocp_demo PRIVATE HoCP::eval hocp_build_flags)
# Benchmark dataset generator and its checks (doc/dataset.md).
add_executable(hocp_make_dataset hocp_make_dataset.cpp)
target_link_libraries(hocp_make_dataset PRIVATE HoCP::eval hocp_build_flags)
add_executable(hocp_check_sensor hocp_check_sensor.cpp)
target_link_libraries(hocp_check_sensor PRIVATE HoCP::render pcl_io hocp_build_flags)
add_executable(hocp_check_dataset hocp_check_dataset.cpp)
target_link_libraries(hocp_check_dataset PRIVATE HoCP::eval opencv_core opencv_imgproc
                      opencv_imgcodecs hocp_build_flags)
# Benchmark runner (doc/benchmark.md): every method on every target, results files.
# The build id (build_id.h) is regenerated at every build; its source changes only with
# the tree's git describe.
set(HOCP_BUILD_ID_SOURCE ${CMAKE_CURRENT_BINARY_DIR}/build_id.cpp)
add_custom_target(hocp_build_id
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${HOCP_BUILD_ID_SOURCE}
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/HoCPBuildId.cmake
  BYPRODUCTS ${HOCP_BUILD_ID_SOURCE}
  COMMENT "build id (git describe)")
add_library(hocp_app_build_id STATIC ${HOCP_BUILD_ID_SOURCE})
target_include_directories(hocp_app_build_id PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
add_dependencies(hocp_app_build_id hocp_build_id)
add_executable(hocp_bench hocp_bench.cpp)
target_link_libraries(hocp_bench PRIVATE HoCP::eval hocp_app_overlay hocp_app_build_id hocp_build_flags)
# Training and registration with the iterative Hough forest.
add_executable(hocp_train hocp_train.cpp)
target_link_libraries(hocp_train PRIVATE HoCP::registration hocp_app_inputs hocp_build_flags)
add_executable(hocp_register hocp_register.cpp)
target_link_libraries(hocp_register PRIVATE HoCP::registration HoCP::eval hocp_app_overlay hocp_app_inputs
                      hocp_build_flags)
# One user's scene and model: every method that can run, side by side, with overlays.
add_executable(hocp_compare hocp_compare.cpp)
target_link_libraries(hocp_compare PRIVATE HoCP::eval hocp_app_overlay hocp_app_inputs pcl_io
                      hocp_build_flags)
# Recovering a known pose from perturbed starts (ICP, PPF, IHF), e.g. on a real scan.
add_executable(hocp_recover hocp_recover.cpp)
target_link_libraries(hocp_recover PRIVATE HoCP::eval hocp_app_inputs pcl_io hocp_build_flags)
# The VTK viewer (PCLVisualizer) lives apart: only it pulls in pcl_visualization.
add_subdirectory(viewer)
