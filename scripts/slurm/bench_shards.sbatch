#!/bin/bash
# Runs hocp_bench in N shards: a Slurm job array of N tasks, one CPU each.
#
#   HOCP_BIN=/path/to/build/bin sbatch --array=0-$((N-1)) \
#       bench_shards.sbatch SHARDS_DIR N [hocp_bench arguments...]
#
# Task I runs `hocp_bench ARGS --shard I/N --out SHARDS_DIR/shard_I --overwrite` (the
# targets whose index % N == I); merge.sbatch then joins SHARDS_DIR/shard_0..shard_{N-1}.
# The arguments after N (--dataset, --methods, --forests, ...) are passed through as
# they are; without them, $HOCP_BENCH_ARGS is used (split on spaces). They must not hold
# --out, --shard or --merge. N is given explicitly so that a single shard can be rerun
# (sbatch --array=3 bench_shards.sbatch SHARDS_DIR N ...); a finished shard's folder is
# replaced. A task that was stopped (out of its time limit, preempted, cancelled) continues
# where it stopped when it runs again with the same arguments: its shard folder keeps a
# progress log, and the task passes --resume then (sbatch --requeue, or the same sbatch
# line again). To start a stopped shard again with other arguments, remove its folder.
# HOCP_BIN: the folder holding hocp_bench (default: hocp_bench on PATH).
# hocp_bench runs --jobs 1 (its default), which fits the one CPU per task; if you pass
# --jobs K, also submit with --cpus-per-task=K.
#SBATCH --job-name=hocp-bench
#SBATCH --cpus-per-task=1
#SBATCH --output=hocp-bench-%A_%a.out
set -euo pipefail

die() { echo "bench_shards: error: $*" >&2; exit 2; }
usage="usage: sbatch --array=0-\$((N-1)) bench_shards.sbatch SHARDS_DIR N [hocp_bench arguments...]"

[ $# -ge 2 ] || die "need SHARDS_DIR and N ($usage)"
shards=$1
n=$2
shift 2
if [ $# -gt 0 ]; then
  args=("$@")
else
  read -r -a args <<< "${HOCP_BENCH_ARGS:-}"
fi
[ ${#args[@]} -gt 0 ] || die "no hocp_bench arguments (give them after N or in HOCP_BENCH_ARGS; $usage)"
for a in "${args[@]}"; do
  case "$a" in --out|--shard|--merge) die "'$a' is set by this script, leave it out of the bench arguments";; esac
done

[[ "$n" =~ ^[1-9][0-9]*$ ]] || die "N must be a positive integer, not '$n' ($usage)"
i=${SLURM_ARRAY_TASK_ID:-}
[[ "$i" =~ ^[0-9]+$ ]] || die "SLURM_ARRAY_TASK_ID is '${i}': submit as a job array ($usage)"
[ "$i" -lt "$n" ] || die "array task $i is not a shard of $n (use --array=0-$((n - 1)))"

if [ -n "${HOCP_BIN:-}" ]; then
  bench="$HOCP_BIN/hocp_bench"
  [ -x "$bench" ] || die "HOCP_BIN='$HOCP_BIN' has no executable hocp_bench"
else
  bench=$(command -v hocp_bench) || die "hocp_bench is not on PATH: set HOCP_BIN to the folder holding it"
fi

mkdir -p "$shards"
out="$shards/shard_$i"
echo "bench_shards: shard $i/$n on $(hostname), ${SLURM_CPUS_PER_TASK:-1} CPU(s) -> $out"
resume=()
if [ -f "$out/.hocp_bench.partial/progress.jsonl" ]; then
  echo "bench_shards: shard $i was stopped before: resuming it"
  resume=(--resume)
fi
"$bench" "${args[@]}" --shard "$i/$n" --out "$out" --overwrite "${resume[@]}"
