# Warnings and sanitizers shared by every target of the project.
add_library(hocp_build_flags INTERFACE)
target_compile_options(hocp_build_flags INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter>)
if(HOCP_SANITIZE AND HOCP_TSAN)
  message(FATAL_ERROR "HOCP_SANITIZE (ASan + UBSan) and HOCP_TSAN cannot share a build: "
                      "configure one build directory for each (scripts/sanitize.sh does)")
endif()
# Debian's libpcl is built as C++14, where PCL_MAKE_ALIGNED_OPERATOR_NEW gives its clouds
# Eigen's class operator new (malloc); our C++17 code would free the clouds libpcl allocates
# (e.g. in loadPolygonFile) with the global delete. The same memory on glibc, but ASan reports
# the mismatch: under the sanitizers our code gets the same class operators as libpcl.
set(HOCP_SANITIZER_DEFINITIONS EIGEN_MALLOC_ALREADY_ALIGNED=1 EIGEN_HAS_CXX17_OVERALIGN=0)
if(HOCP_SANITIZE)
  # -fno-sanitize-recover: a UBSan report fails the test instead of scrolling past.
  # float-cast-overflow (a float out of an int's range cast to it) is not part of GCC's
  # "undefined" group; the clang fuzz builds have it too.
  target_compile_options(hocp_build_flags INTERFACE -fsanitize=address,undefined,float-cast-overflow
                         -fno-sanitize-recover=undefined,float-cast-overflow -fno-omit-frame-pointer)
  # Under ASan Eigen would switch to its own aligned allocator, which does not match
  # Debian's libpcl: clouds freed across the boundary then crash. Use malloc's alignment.
  target_compile_definitions(hocp_build_flags INTERFACE ${HOCP_SANITIZER_DEFINITIONS})
  target_link_options(hocp_build_flags INTERFACE -fsanitize=address,undefined,float-cast-overflow)
endif()
if(HOCP_TSAN)
  target_compile_options(hocp_build_flags INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_compile_definitions(hocp_build_flags INTERFACE ${HOCP_SANITIZER_DEFINITIONS})
  target_link_options(hocp_build_flags INTERFACE -fsanitize=thread)
endif()
# Note: no -march=native. Debian's PCL is built without it and a mismatched Eigen alignment
# breaks the ABI between our code and libpcl.
