#!/usr/bin/env bash
# Installs the Debian 12 packages the project builds with. Needs root (or sudo).
#   --experiments  also what scripts/experiments.sh needs (python3 with matplotlib)
set -euo pipefail
# xvfb, xauth and the Mesa drivers let hocp_view take screenshots without a display
# (its test runs under xvfb-run); doxygen builds the API pages (the doc target); python3
# recomputes the benchmark's figures from its records (test_eval); slurm-wlm and munge run
# the one-node Slurm check of scripts/slurm/ (scripts/test.sh); pybind11, python3-dev, numpy and
# pytest build and test the hocp Python module (python/); clang-format checks the layout.
PKGS=(cmake ninja-build g++ pkg-config git
      libpcl-dev libeigen3-dev libflann-dev libboost-dev libboost-program-options-dev libvtk9-dev
      libopencv-dev libopencv-contrib-dev nlohmann-json3-dev
      libgtest-dev libgmock-dev libbenchmark-dev
      xvfb xauth libgl1-mesa-dri doxygen python3 slurm-wlm munge
      pybind11-dev python3-dev python3-numpy python3-pytest clang-format)
if [ "${1:-}" = "--experiments" ]; then
  PKGS+=(python3 python3-numpy python3-matplotlib time)
fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[hocp] installing: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
