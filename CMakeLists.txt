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
option(HOCP_BUILD_EXAMPLES "Build the tutorial's programs in examples/ (doc/tutorial.md)" ON)
option(HOCP_BUILD_PYTHON "Build the hocp Python module (pybind11; doc/python.md); needs the apps" ON)
option(HOCP_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HOCP_TSAN "Build with ThreadSanitizer (not together with HOCP_SANITIZE)" OFF)
option(HOCP_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; instruments every library)" OFF)
# Shared, as PCL's: a module's private dependencies (pcl_io, VTK through PCL, OpenCV) then
# stay off its users' link lines. The fuzzers link them statically (libFuzzer's coverage).
if(HOCP_BUILD_FUZZERS)
  set(HOCP_SHARED_DEFAULT OFF)
else()
  set(HOCP_SHARED_DEFAULT ON)
endif()
option(HOCP_SHARED_LIBS "Build the HoCP modules as shared libraries" ${HOCP_SHARED_DEFAULT})

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(HoCPWarnings)
include(GNUInstallDirs)
# Installed tools and modules find the installed modules beside them (after GNUInstallDirs:
# CMAKE_INSTALL_LIBDIR is empty before it on a fresh configure).
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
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
set(HOCP_PCL_COMPONENTS common io kdtree search features filters sample_consensus registration segmentation)
find_package(PCL 1.12 REQUIRED COMPONENTS ${HOCP_PCL_COMPONENTS})
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs surface_matching)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

# Before any add_subdirectory: apps/ registers tests too (the viewer's).
if(HOCP_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(core)
add_subdirectory(render)
add_subdirectory(refine)
add_subdirectory(features)
add_subdirectory(ml)
add_subdirectory(registration)
add_subdirectory(detection) # after registration and refine: detection without a box
add_subdirectory(eval) # after registration and detection: it holds the forest's benchmark methods

if(HOCP_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(HOCP_BUILD_TESTS)
  add_subdirectory(test)
endif()
if(HOCP_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(HOCP_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
# The Python module, not in the sanitizer and fuzzer builds (python3 itself is not
# instrumented); its tests compare with hocp_register.
if(HOCP_BUILD_PYTHON AND HOCP_BUILD_APPS AND NOT HOCP_SANITIZE AND NOT HOCP_TSAN AND NOT HOCP_BUILD_FUZZERS)
  add_subdirectory(python)
endif()
# After the tests: the examples register theirs when HOCP_BUILD_TESTS is on.
if(HOCP_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# ---- API pages (doc/Doxyfile.in) ----------------------------------------------------------
# `ninja doc` writes build/doc/html: the public headers and doc/*.md. The doxygen_check test
# runs doxygen on the public headers, the main page and the tutorial with every warning an
# error, so an undocumented or wrongly documented public class, function or member fails.
find_package(Doxygen QUIET)
set(HOCP_DOXYGEN_HEADERS
  "${PROJECT_SOURCE_DIR}/core/include ${PROJECT_SOURCE_DIR}/render/include ${PROJECT_SOURCE_DIR}/features/include \
${PROJECT_SOURCE_DIR}/ml/include ${PROJECT_SOURCE_DIR}/refine/include ${PROJECT_SOURCE_DIR}/registration/include \
${PROJECT_SOURCE_DIR}/eval/include ${PROJECT_SOURCE_DIR}/detection/include")
if(DOXYGEN_FOUND)
  set(HOCP_DOXYGEN_INPUT "${HOCP_DOXYGEN_HEADERS} ${PROJECT_SOURCE_DIR}/doc")
  set(HOCP_DOXYGEN_OUTPUT "${PROJECT_BINARY_DIR}/doc")
  set(HOCP_DOXYGEN_WARN_AS_ERROR NO)
  set(HOCP_DOXYGEN_WARN_LOGFILE "")
  set(HOCP_DOXYGEN_HTML YES)
  configure_file(doc/Doxyfile.in ${PROJECT_BINARY_DIR}/doc/Doxyfile @ONLY)
  add_custom_target(doc COMMAND Doxygen::doxygen ${PROJECT_BINARY_DIR}/doc/Doxyfile
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    COMMENT "API pages: ${PROJECT_BINARY_DIR}/doc/html/index.html" VERBATIM)
endif()
if(HOCP_BUILD_TESTS)
  if(DOXYGEN_FOUND)
    set(HOCP_DOXYGEN_INPUT
      "${HOCP_DOXYGEN_HEADERS} ${PROJECT_SOURCE_DIR}/doc/api.md ${PROJECT_SOURCE_DIR}/doc/tutorial.md")
    set(HOCP_DOXYGEN_OUTPUT "${PROJECT_BINARY_DIR}/doc-check")
    set(HOCP_DOXYGEN_WARN_AS_ERROR FAIL_ON_WARNINGS)
    set(HOCP_DOXYGEN_WARN_LOGFILE "")
    configure_file(doc/Doxyfile.in ${PROJECT_BINARY_DIR}/doc-check/Doxyfile @ONLY)
    add_test(NAME doxygen_check COMMAND Doxygen::doxygen ${PROJECT_BINARY_DIR}/doc-check/Doxyfile
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  else()
    # Not skipped silently: scripts/install_deps.sh installs doxygen.
    add_test(NAME doxygen_check COMMAND ${CMAKE_COMMAND} -E echo
      "doxygen_check: doxygen was not found when configuring (apt-get install doxygen)")
    set_tests_properties(doxygen_check PROPERTIES FAIL_REGULAR_EXPRESSION "not found")
  endif()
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
