#!/usr/bin/env bash
# Installs the built project into a scratch prefix and builds test/consumer against it.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="$(cd "${1:-build}" && pwd)"
prefix="$(mktemp -d)"
trap 'rm -rf "$prefix"' EXIT
cmake --install "$build" --prefix "$prefix/install" > "$prefix/install.log"
cmake -S "$here" -B "$prefix/build" -G Ninja -DCMAKE_PREFIX_PATH="$prefix/install" > "$prefix/configure.log" \
  || { cat "$prefix/configure.log"; exit 1; }
cmake --build "$prefix/build" > "$prefix/build.log" || { cat "$prefix/build.log"; exit 1; }
"$prefix/build/consumer"
echo "consumer: 1 passed, 0 failed"
