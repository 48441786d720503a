#!/usr/bin/env bash
# Installs the Debian 12 packages the project builds with. Needs root (or sudo).
set -euo pipefail
PKGS=(cmake ninja-build g++ pkg-config git
      libpcl-dev libeigen3-dev libflann-dev libboost-dev libvtk9-dev
      libopencv-dev libopencv-contrib-dev nlohmann-json3-dev
      libgtest-dev libgmock-dev libbenchmark-dev)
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
