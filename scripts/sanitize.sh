#!/usr/bin/env bash
# Runs the tests under the sanitizers (issue 6), each in a build directory of its own:
#
#   bash scripts/sanitize.sh asan        # core tests, ASan + UBSan        (build-asan/)
#   bash scripts/sanitize.sh asan-all    # every test, apps and examples too (build-asan/)
#   bash scripts/sanitize.sh tsan        # the concurrent tests, TSan      (build-tsan/)
#   bash scripts/sanitize.sh ci          # asan (what scripts/test.sh runs; TSan's training
#                                        # runs take minutes, so tsan is run by hand)
#
# "Core" are the library tests (render, features, ml, eval, registration, the fuzz
# regressions); asan-all adds the apps' and the examples' tests. Any sanitizer report fails
# the test that caused it: UBSan is built with -fno-sanitize-recover, ASan and TSan exit
# non-zero on their first report. Extra arguments go to ctest (asan) or to the gtest
# binaries (tsan).
# Environment: HOCP_SANITIZE_JOBS (build and ctest parallelism, default nproc).
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-ci}
shift || true
jobs=${HOCP_SANITIZE_JOBS:-$(nproc)}

CORE_TESTS=(test_render test_bop test_synthetic test_ml test_eval test_dataset test_registration
            test_features test_pcl_registration test_fuzz_regressions test_cloud_model test_refine test_detect)
# The tests that run threads: a forest shared by parallel estimators, training and dataset
# rendering with several threads.
TSAN_TESTS=(test_ml test_registration test_pcl_registration test_dataset)
TSAN_FILTER='*ThreadCount*:*ParallelThreads*'

# ASan: leaks are checked; libraries of the system (VTK, OpenMPI via PCL) that leak at exit
# are listed in scripts/lsan.supp. Each sanitizer prints its report and exits with 1.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:exitcode=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/scripts/lsan.supp:print_suppressions=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:exitcode=1:second_deadlock_stack=1:suppressions=$PWD/scripts/tsan.supp}

configure() { # dir cmake-args...
  local dir=$1; shift
  # -O1: compiles faster than -O3 and runs the tests fast enough; -g1: line
  # numbers in the reports at a small cost.
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" \
    -DCMAKE_CXX_FLAGS=-g1 \
    -DHOCP_BUILD_BENCHMARKS=OFF "$@" >/dev/null
}

run_asan() { # all|core
  local dir=build-asan
  if [ "$1" = all ]; then
    configure "$dir" -DHOCP_SANITIZE=ON -DHOCP_BUILD_APPS=ON -DHOCP_BUILD_EXAMPLES=ON
    echo "[sanitize] ASan + UBSan: building every test in $dir"
    cmake --build "$dir" --parallel "$jobs"
    (cd "$dir" && ctest --output-on-failure --timeout 1800 -j "$jobs" -E doxygen_check "${@:2}")
  else
    configure "$dir" -DHOCP_SANITIZE=ON -DHOCP_BUILD_APPS=OFF -DHOCP_BUILD_EXAMPLES=OFF
    echo "[sanitize] ASan + UBSan: building the core tests in $dir"
    cmake --build "$dir" --parallel "$jobs" --target "${CORE_TESTS[@]}"
    # Only the tests built above: a test added to CMake but not to CORE_TESTS (such as the
    # clutter training's, minutes of training under ASan; asan-all runs it) is not "Not Run".
    local only; only=$(IFS='|'; echo "${CORE_TESTS[*]}")
    (cd "$dir" && ctest --output-on-failure --timeout 1800 -j "$jobs" -E doxygen_check -R "^(${only})\$" "${@:2}")
  fi
}

run_tsan() {
  local dir=build-tsan
  configure "$dir" -DHOCP_TSAN=ON -DHOCP_BUILD_APPS=OFF -DHOCP_BUILD_EXAMPLES=OFF
  echo "[sanitize] TSan: building the concurrent tests in $dir"
  cmake --build "$dir" --parallel "$jobs" --target "${TSAN_TESTS[@]}"
  local t
  for t in "${TSAN_TESTS[@]}"; do
    echo "[sanitize] TSan: $t --gtest_filter=$TSAN_FILTER"
    "$dir/bin/$t" --gtest_filter="$TSAN_FILTER" "$@"
  done
}

case $mode in
  asan) run_asan core "$@" ;;
  asan-all) run_asan all "$@" ;;
  tsan) run_tsan "$@" ;;
  ci) run_asan core "$@" ;;
  *) echo "usage: bash scripts/sanitize.sh asan|asan-all|tsan|ci [ctest args...]" >&2; exit 2 ;;
esac
