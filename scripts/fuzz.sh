#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan, every library instrumented) into
# build-fuzz/ and runs each for a bounded time (issue 6; fuzz/README.md).
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
#
# SECONDS_PER_TARGET defaults to 600; TARGETs are forest_load, bop_reader, depth_input
# (default: all three, one after the other). Each target runs on its own working corpus,
# build-fuzz/corpus/<target>, seeded from a copy of fuzz/corpus/<target> (the repository's
# corpus is never written); crash, timeout and OOM inputs go to build-fuzz/findings/<target>/
# and the log to build-fuzz/logs/<target>.log. A target stops at its first finding. Exit
# status 1 if any target found something.
#
# Environment: HOCP_FUZZ_JOBS (ninja -j for the build, default 1), HOCP_FUZZ_ARGS (extra
# libFuzzer flags, e.g. "-jobs=2" or "-only_ascii=1").
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
seconds=${1:-600}
shift || true
all=(forest_load bop_reader depth_input)
targets=()
for t in "${@:-${all[@]}}"; do
  t=${t#fuzz_}
  case " ${all[*]} " in
    *" $t "*) targets+=("$t") ;;
    *) echo "unknown target '$t' (known: ${all[*]})" >&2; exit 2 ;;
  esac
done
[[ "$seconds" =~ ^[0-9]+$ ]] || { echo "SECONDS_PER_TARGET must be a whole number, got '$seconds'" >&2; exit 2; }

# ---- toolchain: clang with libFuzzer and the sanitizer runtimes --------------------------
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
links_fuzzer() {
  local dir
  dir=$(mktemp -d)
  printf '%s\n' '#include <cstddef>' '#include <cstdint>' \
    'extern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }' > "$dir/t.cpp"
  clang++ -fsanitize=fuzzer,address,undefined "$dir/t.cpp" -o "$dir/t" >/dev/null 2>&1
  local rc=$?
  rm -rf "$dir"
  return $rc
}
if ! command -v clang++ >/dev/null || ! links_fuzzer; then
  echo "[fuzz] installing clang and the libFuzzer runtime"
  $SUDO apt-get update -q
  # clang-14 is Debian 12's default; libclang-rt-14-dev holds libFuzzer and the sanitizers.
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends \
    clang libclang-rt-14-dev
  links_fuzzer || { echo "clang++ -fsanitize=fuzzer still does not link" >&2; exit 1; }
fi
bash scripts/install_deps.sh

# ---- build -------------------------------------------------------------------------------
build=$root/build-fuzz
CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DHOCP_BUILD_FUZZERS=ON -DHOCP_BUILD_TESTS=OFF -DHOCP_BUILD_BENCHMARKS=OFF -DHOCP_BUILD_APPS=OFF >/dev/null
cmake --build "$build" -j "${HOCP_FUZZ_JOBS:-1}" --target $(printf 'fuzz_%s ' "${targets[@]}")

# ---- run ---------------------------------------------------------------------------------
# UBSan reports are findings too (halt_on_error); known, still-open reports are listed in
# fuzz/ubsan.supp. The targets' scratch files go under build-fuzz/tmp.
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:symbolize=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1:suppressions=$root/fuzz/ubsan.supp}
export TMPDIR=$build/tmp
mkdir -p "$TMPDIR" "$build/logs"
rm -rf "$TMPDIR"/hocp_fuzz_* # scratch folders a crashed target could not remove
summary=()
status=0
for t in "${targets[@]}"; do
  corpus=$build/corpus/$t
  findings=$build/findings/$t
  log=$build/logs/$t.log
  mkdir -p "$corpus" "$findings"
  cp -r "$root/fuzz/corpus/$t/." "$corpus/" # add the seeds to what earlier runs found
  before=$(find "$findings" -type f | wc -l)
  marker=$build/logs/$t.start
  touch "$marker"
  dict=()
  [ -f "$root/fuzz/$t.dict" ] && dict=(-dict="$root/fuzz/$t.dict")
  echo "[fuzz] $t: ${seconds} s on $corpus (log $log)"
  set +e
  # shellcheck disable=SC2086
  "$build/bin/fuzz_$t" "$corpus" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=4096 \
    -artifact_prefix="$findings/" -print_final_stats=1 "${dict[@]}" ${HOCP_FUZZ_ARGS:-} >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{s += $2} END {print s + 0}')
  after=$(find "$findings" -type f | wc -l)
  if [ "$rc" -ne 0 ] || [ "$after" -gt "$before" ]; then
    status=1
    new=$(find "$findings" -type f -newer "$marker" | head -3 | tr '\n' ' ')
    result="FOUND something (exit $rc; $((after - before)) new file(s) in $findings) $new"
    grep -m3 -E 'ERROR: (AddressSanitizer|libFuzzer|LeakSanitizer)|runtime error|FUZZ FINDING|uncaught exception|deadly signal' "$log" | sed 's/^/    /' || true
  else
    result="nothing found"
  fi
  summary+=("$(printf '%-12s %10s execs  %s' "$t" "$execs" "$result")")
  echo "[fuzz] ${summary[-1]}"
done
echo
echo "[fuzz] summary (${seconds} s per target):"
printf '  %s\n' "${summary[@]}"
exit $status
