# hocp_view: the registration in a PCLVisualizer window or an off-screen screenshot. The
# only target that links pcl_visualization (and through it VTK and X11).
find_package(PCL 1.12 COMPONENTS common io visualization)
find_package(X11)
if(NOT PCL_VISUALIZATION_FOUND OR NOT TARGET pcl_visualization OR NOT X11_FOUND)
  message(WARNING "hocp_view is not built: PCL's visualization module (libpcl-dev with VTK) or "
                  "X11 was not found")
  set(HOCP_VIEW_MISSING_REASON "hocp_view was not built (no PCL visualization or X11)")
else()
  add_executable(hocp_view hocp_view.cpp)
  target_include_directories(hocp_view PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(hocp_view PRIVATE hocp_app_cli hocp_app_scene HoCP::registration HoCP::eval hocp_app_inputs pcl_visualization pcl_io pcl_common
                        ${VTK_LIBRARIES} X11::X11 nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
                        hocp_build_flags)
  # VTK 9 registers its OpenGL and font back ends through module auto-initialisation.
  if(COMMAND vtk_module_autoinit)
    vtk_module_autoinit(TARGETS hocp_view MODULES ${VTK_LIBRARIES})
  endif()
  install(TARGETS hocp_view RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

if(HOCP_BUILD_TESTS)
  find_program(HOCP_XVFB_RUN xvfb-run)
  if(TARGET hocp_view AND HOCP_XVFB_RUN)
    find_package(GTest REQUIRED)
    add_executable(test_hocp_view test_hocp_view.cpp)
    target_link_libraries(test_hocp_view PRIVATE HoCP::registration HoCP::eval pcl_io pcl_common opencv_core
                          opencv_imgcodecs GTest::gtest GTest::gtest_main hocp_build_flags)
    target_include_directories(test_hocp_view PRIVATE ${PROJECT_SOURCE_DIR}/test/apps # app_test_util.h
                               ${CMAKE_CURRENT_SOURCE_DIR})                # view_colours.h
    target_compile_definitions(test_hocp_view PRIVATE HOCP_VIEW_EXE="$<TARGET_FILE:hocp_view>")
    add_dependencies(test_hocp_view hocp_view)
    # A 24-bit screen: the GLX visuals of xvfb-run's default 8-bit screen may not render.
    add_test(NAME hocp_view COMMAND ${HOCP_XVFB_RUN} -a -s "-screen 0 1280x1024x24"
                                    $<TARGET_FILE:test_hocp_view>)
  else()
    # Missing prerequisites fail the test (with the reason) instead of skipping it.
    if(NOT HOCP_VIEW_MISSING_REASON)
      set(HOCP_VIEW_MISSING_REASON "xvfb-run was not found when CMake ran; install xvfb and xauth "
                                   "(scripts/install_deps.sh does) and re-run cmake")
    endif()
    add_test(NAME hocp_view COMMAND ${CMAKE_COMMAND} "-DREASON=${HOCP_VIEW_MISSING_REASON}"
                                    -P ${CMAKE_CURRENT_SOURCE_DIR}/missing_prerequisite.cmake)
  endif()
  set_tests_properties(hocp_view PROPERTIES TIMEOUT 600)
endif()
