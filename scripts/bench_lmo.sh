#!/usr/bin/env bash
# The LM-O benchmark of issue 4, end to end: render the dev scenes, train one forest per
# object at the default configuration (skipping forests that exist), and run hocp_bench
# with the forest methods beside the PPF baselines.
#
#   bash scripts/bench_lmo.sh [WORK_DIR] [extra hocp_bench options...]
#
# WORK_DIR (default /tmp/hocp_lmo) receives dataset/, forests/ and results/. The LM-O data
# is read from ../shared/data/lmo (or $HOCP_LMO). About 8 x 7 min of training on one
# thread and ~40 min of benchmark on this 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-/tmp/hocp_lmo}
shift || true
lmo=${HOCP_LMO:-../shared/data/lmo}
methods=${HOCP_METHODS:-ihf-k0,ihf,ihf+icp,pcl-ppf,pcl-ppf+icp,cv-ppf}
mkdir -p "$work/forests"
bash scripts/build.sh
[ -d "$work/dataset/test" ] || ./build/bin/hocp_make_dataset --src "$lmo" --out "$work/dataset"
for model in "$lmo"/models/obj_*.ply; do
  name=$(basename "$model" .ply)
  if [ -f "$work/forests/$name.ihf" ]; then
    # Reused only if trained at the current defaults' window (not one left from before the
    # defaults moved to the fixed window).
    grep -qa '"window":"fixed"' "$work/forests/$name.ihf" && continue
    echo "$work/forests/$name.ihf was trained with the paper window, not the defaults: move it away" >&2
    exit 1
  fi
  echo "== training $name"
  ./build/bin/hocp_train --model "$model" --units mm --out "$work/forests/$name.ihf"
done
./build/bin/hocp_bench --dataset "$work/dataset" --forests "$work/forests" --methods "$methods" \
  --out "$work/results" "$@"
echo "results: $work/results/summary.md"
