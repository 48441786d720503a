# A tiny outside project: proves that an installed HoCP is usable with find_package, with
# the PCL classes instantiated in the library and, through PCL_NO_PRECOMPILE, for another
# point type.
cmake_minimum_required(VERSION 3.16)
project(hocp_consumer LANGUAGES CXX) # as the README shows it: HoCPConfig enables C for VTK's MPI
set(CMAKE_CXX_STANDARD 17)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release) # the small forest trains in seconds, not minutes
endif()
find_package(HoCP REQUIRED)
add_executable(consumer main.cpp other_point_type.cpp)
target_link_libraries(consumer PRIVATE HoCP::eval HoCP::registration HoCP::features HoCP::render)
