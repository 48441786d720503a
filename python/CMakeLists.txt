# The `hocp` Python module (pybind11 from Debian), built against Debian's python3 (where
# pybind11-dev and python3-numpy live, not a python3 that comes first on PATH), installed
# into lib/python3/dist-packages and tested with pytest (python/tests).
set(HOCP_PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The python3 the module is built for")
set(PYBIND11_FINDPYTHON ON)
set(Python_EXECUTABLE ${HOCP_PYTHON_EXECUTABLE})
find_package(Python 3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG)
if(NOT pybind11_FOUND OR NOT Python_FOUND)
  message(WARNING "the hocp Python module is not built: pybind11-dev or python3-dev was not found "
                  "(scripts/install_deps.sh installs them)")
  set(HOCP_PYTHON_MISSING "pybind11-dev or python3-dev was not found when CMake ran")
else()
  pybind11_add_module(hocp_python NO_EXTRAS hocp_module.cpp) # NO_EXTRAS: no LTO (link time)
  set_target_properties(hocp_python PROPERTIES OUTPUT_NAME hocp
                        LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
  target_link_libraries(hocp_python PRIVATE HoCP::registration HoCP::detection HoCP::eval HoCP::features hocp_build_flags)
  # Installed in lib/python3/dist-packages: the modules are two folders up.
  set_target_properties(hocp_python PROPERTIES INSTALL_RPATH "$ORIGIN/../..")
  install(TARGETS hocp_python LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages)
endif()

if(HOCP_BUILD_TESTS)
  if(HOCP_PYTHON_MISSING)
    add_test(NAME python_tests COMMAND ${CMAKE_COMMAND} -E echo "python_tests: ${HOCP_PYTHON_MISSING}")
    set_tests_properties(python_tests PROPERTIES FAIL_REGULAR_EXPRESSION "not found")
  else()
    # The same pose as the C++ API: the tests compare with hocp_register's --json.
    add_test(NAME python_tests
             COMMAND ${HOCP_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python_tests PROPERTIES TIMEOUT 600
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;HOCP_REGISTER_EXE=$<TARGET_FILE:hocp_register>")
    # The example script of doc/python.md runs as shown there.
    add_test(NAME python_example COMMAND ${HOCP_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/examples/register_demo.py)
    set_tests_properties(python_example PROPERTIES TIMEOUT 300 ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python"
      PASS_REGULAR_EXPRESSION "the object's centre is [0-9.]+ mm from the truth")
  endif()
endif()
