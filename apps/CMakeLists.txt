# Command-line apps; each lands in build/bin.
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
