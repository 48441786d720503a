#!/usr/bin/env bash
# The README's second command: install, check the layout (.clang-format), build, run every
# test (ctest), check that an outside project can find_package(HoCP) against an installed
# copy (and that the tools and the Python module are installed), run the benchmark's
# Slurm workflow on a private one-node cluster (scripts/slurm/local_cluster_check.sh), then
# run the core tests under ASan + UBSan (scripts/sanitize.sh ci, doc/reliability.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/format.sh --check # the layout of .clang-format, before the long build
bash scripts/build.sh
(cd build && ctest --output-on-failure --timeout 900 -j "$(nproc)")
bash test/consumer/run.sh build
# The Slurm check starts daemons of its own and needs root (CI runs as root).
if [ "$(id -u)" -eq 0 ]; then
  HOCP_BIN=$PWD/build/bin bash scripts/slurm/local_cluster_check.sh
else
  echo "[test] the Slurm check (scripts/slurm/local_cluster_check.sh) was not run: it needs root"
fi
bash scripts/sanitize.sh ci
