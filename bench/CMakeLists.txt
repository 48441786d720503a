# Google Benchmark programs (build/bin/bench_*). Run them by hand; CI does not time anything.
add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE HoCP::render benchmark::benchmark hocp_build_flags)
target_compile_definitions(bench_render PRIVATE HOCP_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
add_executable(bench_features bench_features.cpp)
target_link_libraries(bench_features PRIVATE HoCP::features benchmark::benchmark hocp_build_flags)
target_compile_definitions(bench_features PRIVATE HOCP_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
