# libFuzzer targets (clang only; -DHOCP_BUILD_FUZZERS=ON, which also builds every library
# with -fsanitize=fuzzer-no-link,address,undefined). Run them with scripts/fuzz.sh; the
# inputs, corpora and regressions are described in fuzz/README.md.
add_library(hocp_fuzz_entries STATIC fuzz_entries.cpp)
target_include_directories(hocp_fuzz_entries PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hocp_fuzz_entries PUBLIC HoCP::registration HoCP::eval HoCP::ml HoCP::features
  HoCP::render PRIVATE hocp_build_flags)

foreach(target forest_load bop_reader depth_input)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE hocp_fuzz_entries hocp_build_flags)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()

# fuzz_make_seeds fuzz/corpus: regenerates the forest_load and depth_input seeds.
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE hocp_fuzz_entries hocp_build_flags)
