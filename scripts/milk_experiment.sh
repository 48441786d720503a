#!/usr/bin/env bash
# The real-scan experiment of doc/cloud_models.md, end to end: trains a forest from the PCL
# milk-carton scan (a partial point-cloud model) with views in a cone around the side it
# was scanned from, then compares ICP, PPF and the forest at recovering its known pose in
# the real Kinect scene from perturbed starting poses.
#
#   bash scripts/milk_experiment.sh [WORK_DIR]      (default /tmp/hocp_milk)
#
# Writes WORK_DIR/milk.ihf (skipped if it exists), WORK_DIR/train.log and
# WORK_DIR/milk_results.md. Environment: HOCP_BIN (binaries; default: build with
# scripts/build.sh and use build/bin), HOCP_DATA (default ../shared/data), HOCP_TRIALS
# (trials per perturbation level, default 10), HOCP_THREADS (training threads, default 0 =
# all cores). On this 2-core machine: ~6 min of CPU to train, ~15 min of CPU for the trials
# (the default levels, then rotations of 60..180 degrees with 40 and 80 mm).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=${1:-/tmp/hocp_milk}
DATA=${HOCP_DATA:-$ROOT/../shared/data}
TRIALS=${HOCP_TRIALS:-10}
THREADS=${HOCP_THREADS:-0}
mkdir -p "$WORK"
if [ -z "${HOCP_BIN:-}" ]; then
  bash scripts/build.sh
  HOCP_BIN=$ROOT/build/bin
fi
MILK=$DATA/pcl_milk
[ -f "$MILK/milk_model_frame.pcd" ] || { echo "milk_experiment: $MILK/milk_model_frame.pcd is missing" >&2; exit 1; }

# The known pose of milk_model_frame.pcd in the scene (pcl_milk/SOURCE.md): R row by row, t in metres.
GT=0.9688794141,-0.1197122098,0.2166602590,-0.1168268333,-0.9928086356,-0.0261247812,0.2182296314,0.0000000307,-0.9758974475,-0.1589655619,-0.2124980821,0.0421253694
# The scanned side: the unit direction from the model's bounding-box centre to the camera
# of that pose, in the model frame (-R^T t - centre, normalised). Views within 25 degrees of
# it, every in-plane roll (the forest is not told the camera's roll), elevations unrestricted
# (the cone does the selecting), level-3 sphere so that the cone holds ~30 directions.
CONE=-0.1607,-0.1517,0.9753,25
ROLLS=-180,-165,-150,-135,-120,-105,-90,-75,-60,-45,-30,-15,0,15,30,45,60,75,90,105,120,135,150,165

if [ ! -f "$WORK/milk.ihf" ]; then
  echo "== training from the milk scan (log: $WORK/train.log)"
  "$HOCP_BIN/hocp_train" --cloud-model "$MILK/milk_model_frame.pcd" --units m --view-cone "$CONE" \
    --level 3 --elevation -90,90 --rolls "$ROLLS" --g 0.5 --window paper \
    --threads "$THREADS" --out "$WORK/milk.ihf" | tee "$WORK/train.log"
fi
recover() { # out seed extra-args...
  local out=$1 seed=$2
  shift 2
  "$HOCP_BIN/hocp_recover" --scene "$MILK/milk_cartoon_all_small_clorox.pcd" \
    --cloud-model "$MILK/milk_model_frame.pcd" --units m --gt "$GT" --forest "$WORK/milk.ihf" \
    --trials "$TRIALS" --seed "$seed" --out "$out" --overwrite "$@"
}
echo "== recovering the known pose from perturbed starts ($TRIALS trials per level)"
recover "$WORK/recover_default.md" 1
echo "== the same from larger perturbations (beyond the default set)"
recover "$WORK/recover_large.md" 2 --rotations 60,90,135,180 --translations 40,80
{
  echo "# pcl_milk: recovering the known pose (scripts/milk_experiment.sh)"
  echo
  echo "## Default perturbations"
  echo
  cat "$WORK/recover_default.md"
  echo
  echo "## Larger perturbations"
  echo
  cat "$WORK/recover_large.md"
} > "$WORK/milk_results.md.tmp"
mv "$WORK/milk_results.md.tmp" "$WORK/milk_results.md"
echo "results: $WORK/milk_results.md"
