#!/bin/bash
# Merges the shard folders of bench_shards.sbatch into the files one hocp_bench run writes
# (records.jsonl, run.json, summary.json, summary.md, <method>.csv, pr_curves.png).
#
#   HOCP_BIN=/path/to/build/bin sbatch --dependency=afterok:BENCH_JOB \
#       merge.sbatch OUT_DIR SHARDS_DIR N [--overwrite]
#
# Runs `hocp_bench --merge OUT_DIR SHARDS_DIR/shard_0 ... SHARDS_DIR/shard_{N-1}`; the
# shards are named explicitly, so leftovers of an earlier run with more shards are not
# picked up. OUT_DIR must be empty or absent unless --overwrite is given.
# HOCP_BIN: the folder holding hocp_bench (default: hocp_bench on PATH).
#SBATCH --job-name=hocp-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=hocp-merge-%j.out
set -euo pipefail

die() { echo "merge: error: $*" >&2; exit 2; }
usage="usage: sbatch merge.sbatch OUT_DIR SHARDS_DIR N [--overwrite]"

[ $# -ge 3 ] || die "need OUT_DIR, SHARDS_DIR and N ($usage)"
out=$1
shards=$2
n=$3
shift 3
[[ "$n" =~ ^[1-9][0-9]*$ ]] || die "N must be a positive integer, not '$n' ($usage)"
for a in "$@"; do
  [ "$a" = --overwrite ] || die "unknown option '$a' ($usage)"
done

if [ -n "${HOCP_BIN:-}" ]; then
  bench="$HOCP_BIN/hocp_bench"
  [ -x "$bench" ] || die "HOCP_BIN='$HOCP_BIN' has no executable hocp_bench"
else
  bench=$(command -v hocp_bench) || die "hocp_bench is not on PATH: set HOCP_BIN to the folder holding it"
fi

dirs=()
for ((i = 0; i < n; i++)); do
  [ -f "$shards/shard_$i/records.jsonl" ] || die "shard $i of $n is missing or incomplete ('$shards/shard_$i/records.jsonl')"
  dirs+=("$shards/shard_$i")
done
echo "merge: $n shard(s) of '$shards' -> $out"
"$bench" --merge "$out" "${dirs[@]}" "$@"
