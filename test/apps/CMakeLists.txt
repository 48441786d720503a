# The apps run on generated data: `test_apps --make-data` writes it once (fixture
# apps_data), then each test runs the built hocp_compare, hocp_register or hocp_bench.
if(NOT (TARGET hocp_compare AND TARGET hocp_register AND TARGET hocp_bench))
  return()
endif()
set(HOCP_APPS_TEST_DATA ${CMAKE_CURRENT_BINARY_DIR}/apps_data)
add_executable(test_apps test_apps.cpp)
target_include_directories(test_apps PRIVATE ${PROJECT_SOURCE_DIR}/apps)
target_link_libraries(test_apps PRIVATE HoCP::registration HoCP::eval hocp_app_overlay pcl_io
                      opencv_core opencv_imgcodecs GTest::gtest hocp_build_flags)
target_compile_definitions(test_apps PRIVATE
  HOCP_SHARED_DATA="${HOCP_SHARED_DATA}"
  HOCP_APPS_TEST_DATA="${HOCP_APPS_TEST_DATA}"
  HOCP_COMPARE_EXE="$<TARGET_FILE:hocp_compare>"
  HOCP_REGISTER_EXE="$<TARGET_FILE:hocp_register>"
  HOCP_BENCH_EXE="$<TARGET_FILE:hocp_bench>")
# The tests run the apps: build them with the test.
add_dependencies(test_apps hocp_compare hocp_register hocp_bench)
add_test(NAME apps_make_data COMMAND test_apps --make-data ${HOCP_APPS_TEST_DATA})
set_tests_properties(apps_make_data PROPERTIES FIXTURES_SETUP apps_data TIMEOUT 300)
gtest_discover_tests(test_apps DISCOVERY_TIMEOUT 60
  PROPERTIES FIXTURES_REQUIRED apps_data TIMEOUT 300)
