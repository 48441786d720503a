#!/usr/bin/env bash
# The compile time a user pays for each public header: one translation unit that includes
# only that header (and an empty main), compiled as a user's project compiles it against
# the installed package (find_package(HoCP), Release flags), one at a time.
# usage: scripts/header_cost.sh [BUILD] [OUT.tsv]   (default build, /tmp/hocp_header_cost.tsv)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
OUT=${2:-/tmp/hocp_header_cost.tsv}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$BUILD" --prefix "$work/install" > /dev/null
mkdir -p "$work/user"
cat > "$work/user/CMakeLists.txt" <<'CM'
cmake_minimum_required(VERSION 3.16)
project(header_cost LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
find_package(HoCP REQUIRED)
add_executable(tu tu.cpp)
target_link_libraries(tu PRIVATE HoCP::eval HoCP::registration HoCP::refine HoCP::ml HoCP::features HoCP::render)
CM
echo "int main() { return 0; }" > "$work/user/tu.cpp"
cmake -S "$work/user" -B "$work/user/b" -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DCMAKE_PREFIX_PATH="$work/install" > /dev/null 2>&1
cmd=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))[0]['command'])" \
      "$work/user/b/compile_commands.json")
headers=$(cd "$work/install/include" && ls hocp/*/*.h)
total=$(echo "$headers" | wc -l)
printf "header\tseconds\n" > "$OUT.tmp"
i=0
start=$(date +%s)
for h in $headers; do
  i=$((i + 1))
  printf '#include <%s>\nint main() { return 0; }\n' "$h" > "$work/user/tu.cpp"
  t0=$(date +%s%N)
  (cd "$work/user/b" && eval "$cmd") > /dev/null
  ms=$(( ($(date +%s%N) - t0) / 1000000 ))
  s=$(printf "%d.%02d" $((ms / 1000)) $((ms % 1000 / 10)))
  printf "%s\t%s\n" "$h" "$s" >> "$OUT.tmp"
  elapsed=$(( $(date +%s) - start ))
  echo "[$i/$total] $h $s s (ETA $(( elapsed * (total - i) / i )) s)"
done
mv "$OUT.tmp" "$OUT"
echo "wrote $OUT"
