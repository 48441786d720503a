# The apps run as a user runs them, on data `test_apps --make-data` writes once (fixture
# apps_data): test_apps covers the apps that take one scene (hocp_compare, hocp_register,
# hocp_recover, hocp_train), test_dataset_apps the ones that take a BOP dataset
# (hocp_bench, hocp_make_dataset, hocp_check_dataset). Each test runs the built app.
set(HOCP_TESTED_APPS hocp_compare hocp_register hocp_bench hocp_train hocp_recover hocp_make_dataset
                     hocp_check_dataset hocp_check_sensor hocp_detect)
foreach(app IN LISTS HOCP_TESTED_APPS)
  if(NOT TARGET ${app})
    return()
  endif()
endforeach()
set(HOCP_APPS_TEST_DATA ${CMAKE_CURRENT_BINARY_DIR}/apps_data)

function(hocp_add_app_test name)
  add_executable(${name} ${name}.cpp)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/apps)
  target_link_libraries(${name} PRIVATE HoCP::registration HoCP::eval hocp_app_overlay pcl_io
                        opencv_core opencv_imgcodecs GTest::gtest hocp_build_flags)
  set(exes)
  foreach(app IN LISTS HOCP_TESTED_APPS)
    string(TOUPPER ${app} APP)
    list(APPEND exes "${APP}_EXE=\"$<TARGET_FILE:${app}>\"")
  endforeach()
  target_compile_definitions(${name} PRIVATE HOCP_SHARED_DATA="${HOCP_SHARED_DATA}"
                             HOCP_APPS_TEST_DATA="${HOCP_APPS_TEST_DATA}" ${exes})
  # The tests run the apps: build them with the test.
  add_dependencies(${name} ${HOCP_TESTED_APPS})
endfunction()

hocp_add_app_test(test_apps)
target_link_libraries(test_apps PRIVATE nlohmann_json::nlohmann_json)
add_test(NAME apps_make_data COMMAND test_apps --make-data ${HOCP_APPS_TEST_DATA})
set_tests_properties(apps_make_data PROPERTIES FIXTURES_SETUP apps_data TIMEOUT 300)
gtest_discover_tests(test_apps DISCOVERY_TIMEOUT 60 PROPERTIES FIXTURES_REQUIRED apps_data TIMEOUT 300
                     ENVIRONMENT "${HOCP_TEST_ENVIRONMENT}")

hocp_add_app_test(test_dataset_apps)
target_link_libraries(test_dataset_apps PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
gtest_discover_tests(test_dataset_apps DISCOVERY_TIMEOUT 60 PROPERTIES FIXTURES_REQUIRED apps_data TIMEOUT 300
                     ENVIRONMENT "${HOCP_TEST_ENVIRONMENT}")
