# A tiny outside project: proves that an installed HoCP is usable with find_package.
cmake_minimum_required(VERSION 3.16)
project(hocp_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(HoCP REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE HoCP::render)
