#!/usr/bin/env bash
# The README's second command: install, build, run every test (ctest), then check that an
# outside project can find_package(HoCP) against an installed copy.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
(cd build && ctest --output-on-failure --timeout 900 -j "$(nproc)")
bash test/consumer/run.sh build
