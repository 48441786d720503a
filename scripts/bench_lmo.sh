#!/usr/bin/env bash
# The LM-O benchmark end to end: render the dev scenes, train one forest per object at the
# default configuration (skipping forests that exist), and run hocp_bench once on the check
# frames with the forest methods beside every baseline at its fair settings, interleaved
# per target, two targets at a time.
#
#   bash scripts/bench_lmo.sh [WORK_DIR] [extra hocp_bench options...]
#
# WORK_DIR (default /tmp/hocp_lmo) receives dataset/, forests/ and results/. The LM-O data
# is read from ../shared/data/lmo (or $HOCP_LMO). About 8 x 7 min of training on one
# thread, several minutes of PPF training per object, and about an hour of benchmark on
# this 2-core machine (HOCP_JOBS targets at a time, default 2).
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-/tmp/hocp_lmo}
shift || true
lmo=${HOCP_LMO:-../shared/data/lmo}
methods=${HOCP_METHODS:-ihf-k0,ihf,ihf+icp,icp,pcl-ppf,pcl-ppf+icp,cv-ppf,cv-ppf+icp,cv-ppf+pcl-icp,fpfh-sac+icp}
jobs=${HOCP_JOBS:-2}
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
  --frames check --jobs "$jobs" --out "$work/results" "$@"
echo "results: $work/results/summary.md"
