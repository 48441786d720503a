find_package(GTest REQUIRED)
include(GoogleTest)

# hocp_add_test(<name> SOURCES ... LIBS ...): one gtest executable in build/bin, run by ctest.
# HOCP_SHARED_DATA points the tests at ../shared/data (never copied into the repo).
set(HOCP_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "The shared data folder")
# Each build's tests write their temporary files in its own folder (gtest's TempDir() reads
# TEST_TMPDIR; the tests use it, not /tmp): two builds running their tests at once (CI
# beside a developer's build) must not share files.
set(HOCP_TEST_TMPDIR ${PROJECT_BINARY_DIR}/test-tmp)
file(MAKE_DIRECTORY ${HOCP_TEST_TMPDIR})
set(HOCP_TEST_ENVIRONMENT "TEST_TMPDIR=${HOCP_TEST_TMPDIR}/")
function(hocp_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main hocp_build_flags)
  target_compile_definitions(${name} PRIVATE HOCP_SHARED_DATA="${HOCP_SHARED_DATA}")
  if(HOCP_SANITIZE OR HOCP_TSAN)
    # Sanitizer builds run each executable as one test: the forests the tests share are
    # trained once per process (static fixtures), not once per test case.
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES TIMEOUT 1800 ENVIRONMENT "${HOCP_TEST_ENVIRONMENT}")
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
                         ENVIRONMENT "${HOCP_TEST_ENVIRONMENT}")
  endif()
endfunction()

hocp_add_test(test_render SOURCES test_render.cpp LIBS HoCP::render pcl_io)
hocp_add_test(test_bop SOURCES test_bop.cpp LIBS HoCP::eval)
hocp_add_test(test_synthetic SOURCES test_synthetic.cpp LIBS HoCP::render)
hocp_add_test(test_ml SOURCES test_ml.cpp LIBS HoCP::ml)
hocp_add_test(test_eval SOURCES test_eval.cpp LIBS HoCP::eval)
# The records test runs scripts/bench_records.py with Debian's python3.
target_compile_definitions(test_eval PRIVATE HOCP_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/scripts")
hocp_add_test(test_dataset SOURCES test_dataset.cpp LIBS HoCP::render HoCP::eval)
hocp_add_test(test_registration SOURCES test_registration.cpp LIBS HoCP::registration)
hocp_add_test(test_clutter_training SOURCES test_clutter_training.cpp LIBS HoCP::registration)
hocp_add_test(test_features SOURCES test_features.cpp LIBS HoCP::features HoCP::render pcl_io)
hocp_add_test(test_pcl_registration SOURCES test_pcl_registration.cpp LIBS HoCP::registration)
# Replays fuzz/regressions and the fuzz seed corpora through the fuzzers' entry functions.
hocp_add_test(test_fuzz_regressions SOURCES test_fuzz_regressions.cpp ${PROJECT_SOURCE_DIR}/fuzz/fuzz_entries.cpp
  LIBS HoCP::registration HoCP::eval)
target_include_directories(test_fuzz_regressions PRIVATE ${PROJECT_SOURCE_DIR}/fuzz)
target_compile_definitions(test_fuzz_regressions PRIVATE HOCP_FUZZ_DIR="${PROJECT_SOURCE_DIR}/fuzz")

hocp_add_test(test_cloud_model SOURCES test_cloud_model.cpp LIBS HoCP::registration)
add_subdirectory(apps)
hocp_add_test(test_refine SOURCES test_refine.cpp LIBS HoCP::eval HoCP::refine)
hocp_add_test(test_detect SOURCES test_detect.cpp LIBS HoCP::detection HoCP::eval)
