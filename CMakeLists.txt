cmake_minimum_required(VERSION 3.16)
# C is needed: find_package(PCL) pulls VTK::mpi, which needs MPI::MPI_C.
project(HoCP VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Every executable (apps, tests, benchmarks) lands in build/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

option(HOCP_BUILD_TESTS "Build the unit tests" ON)
option(HOCP_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(HOCP_BUILD_APPS "Build the command-line apps" ON)
option(HOCP_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HOCP_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; instruments every library)" OFF)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(HoCPWarnings)
include(GNUInstallDirs)
include(HoCPModule)
if(HOCP_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HOCP_BUILD_FUZZERS needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: "
                        "configure with CC=clang CXX=clang++ (scripts/fuzz.sh does)")
  endif()
  # Coverage and sanitizers inside the libraries too; EIGEN_MALLOC_ALREADY_ALIGNED as for
  # HOCP_SANITIZE (cmake/HoCPWarnings.cmake).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  add_link_options(-fsanitize=address,undefined)
endif()

# PCL 1.13 on Debian has no PCL:: targets; link the plain imported ones (pcl_common, ...)
# rather than ${PCL_LIBRARIES}, which drags VTK and Qt into every binary.
set(HOCP_PCL_COMPONENTS common io kdtree search features filters sample_consensus registration)
find_package(PCL 1.12 REQUIRED COMPONENTS ${HOCP_PCL_COMPONENTS})
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs surface_matching)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(render)
add_subdirectory(features)
add_subdirectory(ml)
add_subdirectory(eval)
add_subdirectory(registration)

if(HOCP_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(HOCP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(test)
endif()
if(HOCP_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(HOCP_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# ---- install / export: find_package(HoCP) for users --------------------------------------
include(CMakePackageConfigHelpers)
include(GNUInstallDirs)
install(EXPORT HoCPTargets NAMESPACE HoCP:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/HoCP)
configure_package_config_file(cmake/HoCPConfig.cmake.in
  ${PROJECT_BINARY_DIR}/HoCPConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/HoCP)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/HoCPConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/HoCPConfig.cmake ${PROJECT_BINARY_DIR}/HoCPConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/HoCP)
