#!/bin/bash
# Checks the Slurm workflow (submit.sh and the three .sbatch scripts) end to end on a
# private one-node Slurm cluster on localhost. Run as root on a machine with the Debian
# packages slurm-wlm and munge installed (apt-get install -y slurm-wlm munge):
#
#   scripts/slurm/local_cluster_check.sh
#
# It starts its own munged (key and socket in WORK/munge), slurmctld and slurmd (config
# WORK/etc/slurm.conf: SlurmctldHost=localhost, NodeName=localhost with the CPUs and memory
# `slurmd -C` reports, proctrack/linuxproc, task/none, no cgroups, no accounting, state in
# WORK), leaving /etc/slurm, /etc/munge and any system daemons alone. Then, on inputs it
# makes itself (test_apps --make-data: a two-frame BOP dataset of object 1), it submits
# submit.sh: a training array with a tiny hocp_train configuration, a bench array of 2
# shards on icp,ihf and the merge; runs hocp_bench once without --shard on the same
# arguments and compares: records.jsonl line for line without the times ("seconds" and the
# stages' seconds), and the recall / f1_0.08 / failures / "targets" lines of summary.json.
# Prints PASS or FAIL (exit status 0 or 1), and stops the daemons it started on every exit.
# Takes about half a minute.
#
# Environment:
#   HOCP_BIN            the built binaries (default: build/bin of this checkout); hocp_bench,
#                       hocp_train and test_apps are copied to WORK/bin and run from there
#   HOCP_SLURM_CHECK_DIR  WORK, removed and remade on every run (default /tmp/hocp_slurm_check)
#   HOCP_SLURM_PORTS    slurmctld,slurmd ports (default 16817,16818: not the standard ones,
#                       so a real Slurm on the machine is not disturbed)
#   HOCP_CHECK_TIMEOUT  seconds to wait for the jobs (default 300)
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
bin=$(realpath -m "${HOCP_BIN:-$here/../../build/bin}")
work=$(realpath -m "${HOCP_SLURM_CHECK_DIR:-/tmp/hocp_slurm_check}")
ports=${HOCP_SLURM_PORTS:-16817,16818}
timeout=${HOCP_CHECK_TIMEOUT:-300}
marker=.hocp_slurm_check

say() { echo "local_cluster_check: $*"; }
die() { echo "local_cluster_check: error: $*" >&2; exit 1; }

status=1 own_work=""
finish() { # on every exit: stop the daemons, then PASS only if everything passed
  local rc=$?
  trap - EXIT INT TERM
  if [ -n "$own_work" ]; then
    if stop_daemons; then say "stopped the daemons it started (munged, slurmctld, slurmd)"; else status=1; fi
  fi
  if [ "$status" = 0 ] && [ "$rc" = 0 ]; then say "PASS (work folder $work)"; exit 0; fi
  say "FAIL"
  exit 1
}
trap finish EXIT
trap 'exit 1' INT TERM

[ "$(id -u)" = 0 ] || die "run as root (it starts munged, slurmctld and slurmd)"
for t in munged mungekey slurmctld slurmd sbatch squeue scontrol scancel sinfo; do
  command -v "$t" >/dev/null || die "'$t' not found: apt-get install -y slurm-wlm munge"
done
for t in hocp_bench hocp_train test_apps; do
  [ -x "$bin/$t" ] || die "no '$bin/$t' (build the project or set HOCP_BIN)"
done
[[ "$ports" =~ ^[0-9]+,[0-9]+$ ]] || die "HOCP_SLURM_PORTS must be CTLD_PORT,SLURMD_PORT, not '$ports'"
ctld_port=${ports%,*}
slurmd_port=${ports#*,}

# Nothing of an outer Slurm job or of the caller's sbatch defaults may leak in.
while read -r v; do unset "$v"; done < <(compgen -e | grep -E '^(SLURM_|SBATCH_|SRUN_|SALLOC_|SQUEUE_)' || true)
unset HOCP_BENCH_ARGS HOCP_TRAIN_ARGS HOCP_SBATCH_ARGS

# --- daemons: started here, stopped by pid on exit -------------------------------------
pid_files=("$work/run/slurmd.pid" "$work/run/slurmctld.pid" "$work/run/munged.pid")

# The pid in FILE if that process is alive and ours (its command line names WORK).
our_pid() {
  local p
  p=$(cat "$1" 2>/dev/null) || return 1
  [[ "$p" =~ ^[0-9]+$ ]] && [ -r "/proc/$p/cmdline" ] || return 1
  [ "$(awk '{print $3}' "/proc/$p/stat" 2>/dev/null)" != Z ] || return 1
  tr '\0' ' ' < "/proc/$p/cmdline" | grep -qF "$work/" || return 1
  echo "$p"
}

stop_daemons() {
  local f p i left=""
  if our_pid "$work/run/slurmctld.pid" >/dev/null; then
    # Jobs first (only ours run on this private cluster), so no slurmstepd is left behind.
    # shellcheck disable=SC2046 # job ids, one word each
    scancel --quiet --full $(squeue -h -o %A 2>/dev/null) 2>/dev/null || true
    for ((i = 0; i < 30; i++)); do
      [ -z "$(squeue -h -o %A 2>/dev/null)" ] && break
      sleep 0.5
    done
  fi
  for f in "${pid_files[@]}"; do
    p=$(our_pid "$f") || continue
    kill -TERM "$p" 2>/dev/null || true
    for ((i = 0; i < 40; i++)); do
      our_pid "$f" >/dev/null || break
      sleep 0.25
    done
    if p=$(our_pid "$f"); then
      kill -KILL "$p" 2>/dev/null || true
      sleep 0.5
    fi
    if our_pid "$f" >/dev/null; then left+=" $(basename "$f" .pid)"; else rm -f "$f"; fi
  done
  [ -z "$left" ] || { echo "local_cluster_check: could not stop:$left" >&2; return 1; }
}

# A rerun: stop what an earlier, interrupted run may have left, then start from scratch.
if [ -e "$work" ]; then
  [ -e "$work/$marker" ] || die "'$work' exists and is not this check's folder (set HOCP_SLURM_CHECK_DIR)"
  own_work=1
  export SLURM_CONF="$work/etc/slurm.conf"
  stop_daemons || die "daemons of an earlier run are still running"
  say "removed the folder of an earlier run (and stopped any of its daemons still running)"
  rm -rf "$work"
fi
own_work=1
mkdir -p "$work"/{bin,etc,run,log,state,spool,munge/key}
touch "$work/$marker"
# A snapshot of the binaries, so that a rebuild during the check cannot swap them mid-run.
for t in hocp_bench hocp_train test_apps; do
  cp "$bin/$t" "$work/bin/$t"
  "$work/bin/$t" --help > /dev/null 2>&1 || die "'$bin/$t --help' fails (a build in progress?)"
done
say "binaries: $bin (copied to $work/bin)"
bin="$work/bin"
chmod 755 "$work" "$work/munge"   # munged wants its socket's folders searchable by all
chmod 700 "$work/munge/key"

for p in "$ctld_port" "$slurmd_port"; do
  if ss -Hltn "sport = :$p" 2>/dev/null | grep -q .; then die "port $p is in use (set HOCP_SLURM_PORTS)"; fi
done

say "munged (key and socket in $work/munge)"
mungekey --create --keyfile="$work/munge/key/munge.key"
munged --key-file="$work/munge/key/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/run/munged.pid" --log-file="$work/log/munged.log" --seed-file="$work/munge/munged.seed" ||
  die "munged did not start: $(tail -n 3 "$work/log/munged.log" 2>/dev/null)"
munge -S "$work/munge/munge.socket" -n | unmunge -S "$work/munge/munge.socket" >/dev/null ||
  die "munge credentials do not round-trip ($work/log/munged.log)"

node=$(slurmd -C | head -n 1)
[[ "$node" == NodeName=* ]] || die "slurmd -C printed '$node'"
node="NodeName=localhost NodeAddr=127.0.0.1 ${node#NodeName=* } State=UNKNOWN"
cat > "$work/etc/slurm.conf" <<EOF
# Written by scripts/slurm/local_cluster_check.sh: a private one-node cluster.
ClusterName=hocpcheck
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$work/munge/munge.socket
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MinJobAge=3600
$node
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$work/etc/slurm.conf"
say "slurm.conf: $node"

slurmctld -c -f "$SLURM_CONF" || die "slurmctld did not start ($work/log/slurmctld.log)"
slurmd -f "$SLURM_CONF" -N localhost || die "slurmd did not start ($work/log/slurmd.log)"
for ((i = 0; ; i++)); do
  state=$(sinfo -h -n localhost -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  [ "$i" -lt 60 ] || die "node localhost is '${state:-unreachable}' after 30 s; logs: $work/log/slurmctld.log, $work/log/slurmd.log"
  sleep 0.5
done
say "cluster up: $(sinfo -h -o '%P %a %D %T %N %c CPUs')"

# --- the arguments failing clearly ---------------------------------------------------
fails=()
expect_refusal() { # WHAT TEXT COMMAND...: COMMAND exits non-zero, printing TEXT
  local what=$1 text=$2 out
  shift 2
  if out=$("$@" 2>&1); then fails+=("$what: accepted"); return; fi
  grep -qF -- "$text" <<< "$out" || fails+=("$what: no '$text' in: $out")
}
expect_refusal "submit.sh without arguments" "no arguments" "$here/submit.sh"
expect_refusal "submit.sh without --shards" "--shards N is required" \
  "$here/submit.sh" --forests "$work/x" --out "$work/x" -- --dataset x --methods icp
expect_refusal "submit.sh with --out in the bench arguments" "set by submit.sh" \
  "$here/submit.sh" --forests "$work/x" --out "$work/x" --shards 2 -- --out y
expect_refusal "bench_shards.sbatch outside an array" "SLURM_ARRAY_TASK_ID" \
  env HOCP_BIN="$bin" bash "$here/bench_shards.sbatch" "$work/x" 2 --dataset x --methods icp
expect_refusal "train_forests.sbatch without folders" "no models folder" bash "$here/train_forests.sbatch"
expect_refusal "merge.sbatch without N" "need OUT_DIR, SHARDS_DIR and N" bash "$here/merge.sbatch" "$work/x" "$work/y"

# --- the workflow on Slurm -------------------------------------------------------------
"$bin/test_apps" --make-data "$work/data" > "$work/log/make_data.log"
tiny="--level 0 --rolls 0 --scales 1 --radii 0.8 --patches 20 --N 48 --d 128 --trees 1 --tree-depth 8 --min-leaf 8 --templates 5 --thresholds 5"
# shellcheck disable=SC2054 # icp,ihf is one argument
bench_args=(--dataset "$work/data/bop" --methods icp,ihf)
t0=$(date +%s)
HOCP_BIN="$bin" "$here/submit.sh" --models "$work/data/bop/models" --forests "$work/forests" \
  --train-args "$tiny" --train-sbatch-args "--cpus-per-task=2" --shards 2 --out "$work/merged" --work "$work/slurm" -- "${bench_args[@]}" \
  | tee "$work/log/submit.out"
jobs=$(grep -oE '^(train|bench|merge)_job=[0-9]+' "$work/log/submit.out" | cut -d= -f2 | tr '\n' ' ')
[ "$(wc -w <<< "$jobs")" = 3 ] || die "submit.sh did not print three job ids"

for ((i = 0; ; i++)); do
  [ -z "$(squeue -h -o %A)" ] && break
  [ "$i" -lt $((timeout * 2)) ] || die "jobs still queued after $timeout s: $(squeue -h -o '%A %T %R' | tr '\n' ';')"
  sleep 0.5
done
say "jobs done in $(($(date +%s) - t0)) s:"
states_ok=1
for j in $jobs; do
  while read -r line; do
    name=$(grep -oE 'JobName=[^ ]+' <<< "$line" | cut -d= -f2)
    task=$(grep -oE 'ArrayTaskId=[^ ]+' <<< "$line" | cut -d= -f2 || true)
    st=$(grep -oE 'JobState=[^ ]+' <<< "$line" | cut -d= -f2)
    ec=$(grep -oE ' ExitCode=[^ ]+' <<< "$line" | cut -d= -f2)
    echo "  job $j${task:+ task $task} $name: $st (exit $ec)"
    [ "$st" = COMPLETED ] || states_ok=""
  done < <(scontrol -o show job "$j")
done
if [ -z "$states_ok" ]; then
  for f in "$work"/slurm/logs/*; do echo "--- $f"; cat "$f"; done
  die "a job did not complete"
fi

# --- the checks ------------------------------------------------------------------------
forest="$work/forests/obj_000001.ihf"
[ -s "$forest" ] || fails+=("the training array wrote no $forest")
if [ -s "$forest" ]; then
  sum=$(md5sum < "$forest")
  # shellcheck disable=SC2086 # $tiny is a list of options
  out=$(SLURM_ARRAY_TASK_ID=1 HOCP_BIN="$bin" bash "$here/train_forests.sbatch" \
    "$work/data/bop/models" "$work/forests" $tiny 2>&1) || fails+=("rerunning training task 1 failed: $out")
  grep -qF ": training with 2 CPU(s)" "$work"/slurm/logs/train_*_1.out ||
    fails+=("the training task did not get its 2 CPUs (--train-sbatch-args)")
  grep -q "exists, skipped" <<< "$out" || fails+=("an existing forest was not skipped: $out")
  [ "$(md5sum < "$forest")" = "$sum" ] || fails+=("an existing forest was rewritten")
fi
for s in 0 1; do
  [ -s "$work/slurm/shards/shard_$s/records.jsonl" ] || fails+=("shard $s has no records")
  grep -qF "shard $s/2: " "$work/slurm/logs/bench_"*"_$s.out" || fails+=("the log of shard $s does not show --shard $s/2")
done
for f in records.jsonl run.json summary.json summary.md icp.csv ihf.csv pr_curves.png; do
  [ -s "$work/merged/$f" ] || fails+=("the merge wrote no $f")
done

say "local run: hocp_bench ${bench_args[*]} --forests $work/forests --out $work/local"
"$bin/hocp_bench" "${bench_args[@]}" --forests "$work/forests" --out "$work/local" > "$work/log/local_bench.log" 2>&1 ||
  { cat "$work/log/local_bench.log"; die "the local hocp_bench run failed"; }

# (and the stages' seconds: ["name",seconds] -> ["name"])
no_seconds() { sed -E -e 's/,"seconds":[^,}]*//' -e 's/(\["[^"]*"),[-+0-9.eE]+\]/\1]/g' "$1"; }
figures() { grep -E 'recall|f1_0\.08|failures|"targets"' "$1" || true; }
for f in merged local; do
  r="$work/$f/records.jsonl"
  [ -s "$r" ] && [ "$(grep -c '"seconds":' "$r")" = "$(wc -l < "$r")" ] ||
    fails+=("$f/records.jsonl is empty or has lines without \"seconds\"")
done
lines=$(wc -l < "$work/local/records.jsonl")
if diff <(no_seconds "$work/merged/records.jsonl") <(no_seconds "$work/local/records.jsonl") > "$work/log/records.diff"; then
  say "records.jsonl: merged = local, $lines lines (without the times)"
else
  fails+=("records.jsonl differ (without the times): $work/log/records.diff")
fi
nfig=$(figures "$work/local/summary.json" | wc -l)
[ "$nfig" -gt 0 ] || fails+=("summary.json has no recall/f1_0.08/failures lines")
if diff <(figures "$work/merged/summary.json") <(figures "$work/local/summary.json") > "$work/log/summary.diff"; then
  say "summary.json: merged = local on its $nfig recall/f1_0.08/failures/targets lines"
else
  fails+=("summary.json figures differ: $work/log/summary.diff")
fi

if [ ${#fails[@]} -gt 0 ]; then
  for f in "${fails[@]}"; do echo "local_cluster_check: failed: $f" >&2; done
  exit 1
fi
status=0
