#!/bin/bash
# Submits the HoCP benchmark workflow to Slurm: training array -> bench shard array -> merge,
# each waiting for the previous one to succeed (--dependency=afterok, --kill-on-invalid-dep).
#
#   HOCP_BIN=/path/to/build/bin scripts/slurm/submit.sh \
#       --forests DIR --shards N --out DIR [options] -- HOCP_BENCH_ARGUMENTS...
#
#   --forests DIR     the forests folder: trained into (with --models) and given to hocp_bench
#   --shards N        bench array of N tasks, one CPU each (bench_shards.sbatch)
#   --out DIR         the merged results (merge.sbatch); must be empty or absent unless --overwrite
#   --work DIR        shard folders (DIR/shards/shard_I) and job logs (DIR/logs)
#                     (default: OUT.slurm next to OUT)
#   --models DIR      also train the missing forests first, one array task per object
#                     (train_forests.sbatch); without it no training job is submitted
#   --objects 1,5,8   the object ids to train (default: every obj_XXXXXX.ply in --models)
#   --train-args "A"  hocp_train options (default $HOCP_TRAIN_ARGS), e.g. "--level 1 --trees 2"
#   --sbatch-args "A" extra sbatch options for every job (default $HOCP_SBATCH_ARGS),
#                     e.g. "--partition=cpu --time=04:00:00"
#   --train-sbatch-args "A"  extra sbatch options of the training array only, e.g.
#                     "--cpus-per-task=8 --time=12:00:00" (hocp_train gets --threads 8)
#   --overwrite       replace the results in --out
# The arguments after -- go to hocp_bench (default: $HOCP_BENCH_ARGS split on spaces), e.g.
#   -- --dataset /data/lmo --methods icp,ihf,ihf+icp --frames check
# leaving out --out, --shard and --forests (set here). HOCP_BIN: the folder holding
# hocp_train and hocp_bench (default: found on PATH). It is exported to the jobs, so it
# must be valid on the compute nodes too; give the folders on a shared file system.
# Prints the job ids, one per line: train_job=ID (when training), bench_job=ID, merge_job=ID.
set -euo pipefail

die() { echo "submit.sh: error: $*" >&2; exit 2; }
usage() { sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; }

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
forests="" shards="" out="" work="" models="" objects="" overwrite=""
train_args=${HOCP_TRAIN_ARGS:-}
sbatch_args=${HOCP_SBATCH_ARGS:-}
train_sbatch_args=""
bench_args=()
have_bench_args=""
[ $# -gt 0 ] || { usage >&2; die "no arguments"; }
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --forests|--shards|--out|--work|--models|--objects|--train-args|--sbatch-args|--train-sbatch-args)
      [ $# -ge 2 ] || die "$1 needs a value"
      case "$1" in
        --forests) forests=$2 ;; --shards) shards=$2 ;; --out) out=$2 ;; --work) work=$2 ;;
        --models) models=$2 ;; --objects) objects=$2 ;; --train-args) train_args=$2 ;;
        --sbatch-args) sbatch_args=$2 ;; --train-sbatch-args) train_sbatch_args=$2 ;;
      esac
      shift 2 ;;
    --overwrite) overwrite=--overwrite; shift ;;
    --) shift; bench_args=("$@"); have_bench_args=1; break ;;
    *) die "unknown option '$1' (--help lists them; hocp_bench arguments go after --)" ;;
  esac
done
[ -n "$have_bench_args" ] || read -r -a bench_args <<< "${HOCP_BENCH_ARGS:-}"

[ -n "$forests" ] || die "--forests DIR is required"
[ -n "$shards" ] || die "--shards N is required"
[ -n "$out" ] || die "--out DIR is required"
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || die "--shards must be a positive integer, not '$shards'"
[ ${#bench_args[@]} -gt 0 ] || die "no hocp_bench arguments: give them after -- (e.g. -- --dataset DIR --methods icp,ihf) or in HOCP_BENCH_ARGS"
for a in "${bench_args[@]}"; do
  case "$a" in
    --out|--shard|--merge|--forests) die "'$a' is set by submit.sh, leave it out of the hocp_bench arguments" ;;
    --overwrite) die "'--overwrite' is a submit.sh option here (it replaces the merged results)" ;;
  esac
done

for tool in hocp_bench ${models:+hocp_train}; do
  if [ -n "${HOCP_BIN:-}" ]; then
    [ -x "$HOCP_BIN/$tool" ] || die "HOCP_BIN='$HOCP_BIN' has no executable $tool"
  else
    command -v "$tool" >/dev/null || die "$tool is not on PATH: set HOCP_BIN to the folder holding it"
  fi
done
command -v sbatch >/dev/null || die "sbatch not found (is this a Slurm submit host?)"

# Absolute paths: the jobs run in the submission folder, maybe on other nodes.
forests=$(realpath -m "$forests")
out=$(realpath -m "$out")
work=$(realpath -m "${work:-$out.slurm}")
if [ -n "${HOCP_BIN:-}" ]; then HOCP_BIN=$(realpath "$HOCP_BIN"); export HOCP_BIN; fi
if [ -d "$out" ] && [ -n "$(ls -A "$out")" ] && [ -z "$overwrite" ]; then
  die "--out '$out' is not empty (pass --overwrite to replace its results)"
fi
mkdir -p "$forests" "$work/logs" "$work/shards"

read -r -a common <<< "$sbatch_args"
common+=(--parsable --export=ALL --kill-on-invalid-dep=yes)
jobid() { local id; id=$(sbatch "$@") || die "sbatch failed: sbatch $*"; echo "${id%%;*}"; }

dependency=()
if [ -n "$models" ]; then
  models=$(realpath "$models") || die "no models folder '$models'"
  [ -d "$models" ] || die "no models folder '$models'"
  if [ -z "$objects" ]; then
    ids=()
    for f in "$models"/obj_[0-9]*.ply; do
      [ -e "$f" ] || continue
      b=$(basename "$f" .ply)
      ids+=("$((10#${b#obj_}))")
    done
    [ ${#ids[@]} -gt 0 ] || die "no obj_XXXXXX.ply in '$models'"
    objects=$(IFS=,; echo "${ids[*]}")
  fi
  [[ "$objects" =~ ^[0-9]+(,[0-9]+)*$ ]] || die "--objects must be ids like 1,5,8, not '$objects'"
  read -r -a tsb <<< "$train_sbatch_args"
  read -r -a targs <<< "$train_args"
  train_job=$(jobid "${common[@]}" "${tsb[@]}" --array="$objects" \
    --output="$work/logs/train_%A_%a.out" "$here/train_forests.sbatch" "$models" "$forests" "${targs[@]}")
  echo "train_job=$train_job"
  dependency=(--dependency="afterok:$train_job")
fi

bench_job=$(jobid "${common[@]}" "${dependency[@]}" --array="0-$((shards - 1))" \
  --output="$work/logs/bench_%A_%a.out" "$here/bench_shards.sbatch" "$work/shards" "$shards" \
  "${bench_args[@]}" --forests "$forests")
echo "bench_job=$bench_job"

merge_job=$(jobid "${common[@]}" --dependency="afterok:$bench_job" --output="$work/logs/merge_%j.out" \
  "$here/merge.sbatch" "$out" "$work/shards" "$shards" $overwrite)
echo "merge_job=$merge_job"
echo "submit.sh: results in '$out' once job $merge_job completes; logs in '$work/logs'" >&2
