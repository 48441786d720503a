#!/usr/bin/env bash
# The README's first command: install, build, and run the demo on its built-in scene.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
./build/bin/hocp_demo "$@"
