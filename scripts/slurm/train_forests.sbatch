#!/bin/bash
# Trains one HoCP forest per object: a Slurm job array whose task ids are the object ids.
#
#   HOCP_BIN=/path/to/build/bin sbatch --array=1,5,8 \
#       train_forests.sbatch MODELS_DIR FORESTS_DIR [hocp_train options...]
#
# Task K trains MODELS_DIR/obj_00000K.ply (a BOP models folder, meshes in mm) into
# FORESTS_DIR/obj_00000K.ihf with `hocp_train --model ... --units mm --threads C`, C being
# the task's CPUs (--cpus-per-task, default 1). The options after the two folders go to
# hocp_train after these, so they win (e.g. --level 1 --patches 50 --threads 4). Without
# them, $HOCP_TRAIN_ARGS is used (split on spaces).
# MODELS_DIR and FORESTS_DIR may also be given as $HOCP_MODELS and $HOCP_FORESTS.
# HOCP_BIN: the folder holding hocp_train (default: hocp_train on PATH).
#
# A forest that exists is skipped (delete it to retrain). The forest is written to a
# temporary file in FORESTS_DIR and renamed when complete, so a killed task leaves no
# forest that a rerun would skip. Slurm's own array limit (MaxArraySize, default 1001)
# bounds the object ids.
#SBATCH --job-name=hocp-train
#SBATCH --cpus-per-task=1
#SBATCH --output=hocp-train-%A_%a.out
set -euo pipefail

die() { echo "train_forests: error: $*" >&2; exit 2; }

models=${1:-${HOCP_MODELS:-}}
forests=${2:-${HOCP_FORESTS:-}}
[ -n "$models" ] || die "no models folder (usage: sbatch --array=IDS train_forests.sbatch MODELS_DIR FORESTS_DIR [hocp_train options...])"
[ -n "$forests" ] || die "no forests folder (usage: sbatch --array=IDS train_forests.sbatch MODELS_DIR FORESTS_DIR [hocp_train options...])"
shift $(( $# < 2 ? $# : 2 ))
if [ $# -gt 0 ]; then
  extra=("$@")
else
  read -r -a extra <<< "${HOCP_TRAIN_ARGS:-}"
fi

for a in "${extra[@]}"; do
  case "$a" in --model|--cloud-model|--out) die "'$a' is set by this script (the task id picks the object)";; esac
done

id=${SLURM_ARRAY_TASK_ID:-}
[[ "$id" =~ ^[0-9]+$ ]] || die "SLURM_ARRAY_TASK_ID is '${id}': submit with sbatch --array=OBJECT_IDS (e.g. --array=1,5,8)"

if [ -n "${HOCP_BIN:-}" ]; then
  train="$HOCP_BIN/hocp_train"
  [ -x "$train" ] || die "HOCP_BIN='$HOCP_BIN' has no executable hocp_train"
else
  train=$(command -v hocp_train) || die "hocp_train is not on PATH: set HOCP_BIN to the folder holding it"
fi

name=$(printf 'obj_%06d' "$((10#$id))")
mesh="$models/$name.ply"
forest="$forests/$name.ihf"
[ -d "$models" ] || die "no models folder '$models'"
[ -f "$mesh" ] || die "object $id: no mesh '$mesh'"
mkdir -p "$forests"

if [ -e "$forest" ]; then
  echo "train_forests: '$forest' exists, skipped (delete it to retrain)"
  exit 0
fi

part="$forests/.$name.ihf.${SLURM_JOB_ID:-$$}.part"
trap 'rm -f "$part"' EXIT
echo "train_forests: object $id on $(hostname): training with ${SLURM_CPUS_PER_TASK:-1} CPU(s), $mesh -> $forest"
"$train" --model "$mesh" --units mm --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$part" --overwrite "${extra[@]}"
[ -e "$forest" ] && die "'$forest' appeared while training (two tasks for object $id?); kept it, dropped this one"
mv "$part" "$forest"
echo "train_forests: wrote '$forest'"
