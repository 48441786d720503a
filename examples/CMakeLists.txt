# The tutorial's programs (doc/tutorial.md). Built inside the HoCP tree, or on their own
# against an installed HoCP:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<prefix>
cmake_minimum_required(VERSION 3.16)
project(hocp_examples LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

if(NOT TARGET HoCP::registration) # not inside the HoCP build
  find_package(HoCP REQUIRED)
endif()

add_executable(train_forest train_forest.cpp)
target_link_libraries(train_forest PRIVATE HoCP::registration)

add_executable(register_object register_object.cpp)
target_link_libraries(register_object PRIVATE HoCP::registration HoCP::eval)

add_executable(ihf_icp ihf_icp.cpp)
target_link_libraries(ihf_icp PRIVATE HoCP::registration HoCP::eval pcl_io) # pcl::io::loadPCDFile

if(TARGET hocp_registration AND HOCP_BUILD_TESTS) # HoCP's own build: run them as tests
  include(tests.cmake)
endif()
