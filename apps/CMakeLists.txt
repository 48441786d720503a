# Command-line apps; each lands in build/bin.
# The build id (build_id.h: --version of every tool, hocp_bench's run.json) is regenerated
# at every build; its source changes only with the tree's git describe.
set(HOCP_BUILD_ID_SOURCE ${CMAKE_CURRENT_BINARY_DIR}/build_id.cpp)
add_custom_target(hocp_build_id
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${HOCP_BUILD_ID_SOURCE}
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/HoCPBuildId.cmake
  BYPRODUCTS ${HOCP_BUILD_ID_SOURCE}
  COMMENT "build id (git describe)")
add_library(hocp_app_build_id STATIC ${HOCP_BUILD_ID_SOURCE})
target_include_directories(hocp_app_build_id PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
add_dependencies(hocp_app_build_id hocp_build_id)
# One command-line parser for every tool (cli.h).
find_package(Boost REQUIRED COMPONENTS program_options)
add_library(hocp_app_cli STATIC cli.cpp)
target_include_directories(hocp_app_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hocp_app_cli PRIVATE Boost::program_options hocp_app_build_id hocp_build_flags)
# The --camera and --gt readers, shared by the apps that take a user's scene.
add_library(hocp_app_inputs STATIC inputs.cpp)
target_link_libraries(hocp_app_inputs PUBLIC HoCP::render PRIVATE nlohmann_json::nlohmann_json hocp_build_flags)

# The scene (--scene S.pcd or --depth D.png --camera CAM) of every tool that registers.
add_library(hocp_app_scene STATIC scene_input.cpp)
target_link_libraries(hocp_app_scene PUBLIC HoCP::render hocp_app_cli PRIVATE hocp_app_inputs HoCP::eval pcl_io
                      hocp_build_flags)

# Pose overlays shared by hocp_register, hocp_compare and hocp_bench.
add_library(hocp_app_overlay STATIC overlay.cpp)
target_link_libraries(hocp_app_overlay PUBLIC HoCP::render PRIVATE
                      opencv_core opencv_imgproc opencv_imgcodecs hocp_build_flags)

add_executable(hocp_demo hocp_demo.cpp)
target_link_libraries(hocp_demo PRIVATE hocp_app_cli HoCP::eval hocp_build_flags)
# Benchmark dataset generator and its checks (doc/dataset.md).
add_executable(hocp_make_dataset hocp_make_dataset.cpp)
target_link_libraries(hocp_make_dataset PRIVATE hocp_app_cli HoCP::eval hocp_build_flags)
add_executable(hocp_check_sensor hocp_check_sensor.cpp)
target_link_libraries(hocp_check_sensor PRIVATE hocp_app_cli HoCP::render pcl_io hocp_build_flags)
# Its scan is found in the data folder beside the source tree (or --data, $HOCP_DATA).
target_compile_definitions(hocp_check_sensor PRIVATE HOCP_DEFAULT_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
add_executable(hocp_check_dataset hocp_check_dataset.cpp)
target_link_libraries(hocp_check_dataset PRIVATE hocp_app_cli HoCP::eval opencv_core opencv_imgproc
                      opencv_imgcodecs hocp_build_flags)
# Benchmark runner (doc/benchmark.md): every method on every target, results files.
add_executable(hocp_bench hocp_bench.cpp)
target_link_libraries(hocp_bench PRIVATE HoCP::eval hocp_app_overlay hocp_app_build_id hocp_app_cli hocp_build_flags)
# Training and registration with the iterative Hough forest.
add_executable(hocp_train hocp_train.cpp)
target_link_libraries(hocp_train PRIVATE hocp_app_cli HoCP::registration hocp_app_inputs hocp_build_flags)
add_executable(hocp_register hocp_register.cpp)
target_link_libraries(hocp_register PRIVATE hocp_app_cli hocp_app_scene HoCP::registration HoCP::eval hocp_app_overlay hocp_app_inputs
                      nlohmann_json::nlohmann_json hocp_build_flags)
# Detection without a box: every instance of every known object in one image (issue 19).
add_executable(hocp_detect hocp_detect.cpp)
target_link_libraries(hocp_detect PRIVATE hocp_app_cli hocp_app_scene hocp_app_inputs HoCP::detection HoCP::eval hocp_app_overlay
                      nlohmann_json::nlohmann_json hocp_build_flags)
# One user's scene and model: every method that can run, side by side, with overlays.
add_executable(hocp_compare hocp_compare.cpp)
target_link_libraries(hocp_compare PRIVATE hocp_app_cli hocp_app_scene HoCP::eval hocp_app_overlay hocp_app_inputs pcl_io
                      hocp_build_flags)
# Recovering a known pose from perturbed starts (ICP, PPF, IHF), e.g. on a real scan.
add_executable(hocp_recover hocp_recover.cpp)
target_link_libraries(hocp_recover PRIVATE hocp_app_cli hocp_app_scene HoCP::eval hocp_app_inputs pcl_io hocp_build_flags)
# The VTK viewer (PCLVisualizer) lives apart: only it pulls in pcl_visualization.
add_subdirectory(viewer)

# cmake --install puts the tools beside the libraries (bin/) and the examples' sources
# with the documentation.
install(TARGETS hocp_demo hocp_train hocp_register hocp_compare hocp_recover hocp_bench hocp_make_dataset
                hocp_check_sensor hocp_check_dataset hocp_detect RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/examples/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)
