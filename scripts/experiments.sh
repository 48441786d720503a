#!/usr/bin/env bash
# Reruns every experiment of doc/results.md and writes its tables and figures.
#
#   bash scripts/experiments.sh [WORK_DIR]     (default /tmp/hocp_experiments)
#
# Stages (each skips what WORK_DIR already holds, so an interrupted run resumes):
#   1. the LM-O dev dataset (hocp_make_dataset)
#   2. the interclass forests: all eight objects at the library's training defaults
#   3. the intraclass study forests: two objects, one forest per option value, at the
#      study protocol (the paper's base configuration, with three in-plane rolls instead
#      of seven; it is pinned here, so the study does not move when the defaults do)
#   4. the study benches (ihf-k0, ihf) and the inference-option benches on the base forest,
#      on the tune frames (image id < 300)
#   5. the pcl-ppf rotation clustering threshold on the tune frames; the forests trained on
#      clutter (issue 15) against the default ones, tune and check frames; the paper's
#      configuration forests, and they and the single-change arms against the defaults on
#      the tune frames; then the headline, interleaved per target on the check frames
#      (image id >= 300): every method on a quarter of the targets (with the cheaper
#      baseline settings of earlier reports and the paper's inference and configuration
#      as extra rows), the headline methods on all of them; the stage breakdown; the same
#      headline on the plain scene (no distractors)
#   6. the real-scan experiment (scripts/milk_experiment.sh)
#   7. scripts/make_results.py: WORK_DIR/results_tables.md, doc/figures/results_*.png, and
#      the generated tables of doc/results.md
# Environment: HOCP_BIN (binaries; default: build with scripts/build.sh and use build/bin),
# HOCP_JOBS (parallel training/bench jobs, default 2), HOCP_FORESTS (a folder of
# obj_XXXXXX.ihf trained at the defaults, to reuse instead of stage 2), HOCP_PAPER_FORESTS
# (the same at the paper's g = 1/2 and window, for stage 5b), HOCP_STUDY_ONLY (stop after
# stage 4 and write the study tables alone).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=${1:-/tmp/hocp_experiments}
JOBS=${HOCP_JOBS:-2}
DATA=${HOCP_DATA:-$ROOT/../shared/data}
mkdir -p "$WORK"
WORK=$(cd "$WORK" && pwd)

if [ -z "${HOCP_BIN:-}" ]; then
  bash scripts/install_deps.sh --experiments
  bash scripts/build.sh
  HOCP_BIN=$ROOT/build/bin
else
  bash scripts/install_deps.sh --experiments
fi
BIN=$HOCP_BIN
export BIN WORK DATA
log() { echo "[experiments $(date +%H:%M:%S)] $*"; }

# The two study objects (doc/results.md says why): ape, the smallest, and driller, the largest.
STUDY_OBJECTS=(1 8)
ALL_OBJECTS=(1 5 6 8 9 10 11 12)
# The study's base: the paper's g = 1/2 and window, and (STUDY_INFER) the paper's output of
# the last iteration without the silhouette mask. Each row changes one thing from it.
STUDY_TRAIN="--rolls -30,0,30 --g 0.5 --window paper"
# The base's flags with a configuration's own in place of the ones it changes (hocp_train
# refuses a flag given twice). Every flag here takes one value.
study_train() { # config-args
  local -a base=($STUDY_TRAIN) own=($1) out=()
  local i
  for ((i = 0; i < ${#base[@]}; i += 2)); do
    [[ " ${own[*]} " == *" ${base[i]} "* ]] || out+=("${base[i]}" "${base[i+1]}")
  done
  echo "${out[*]} ${own[*]}"
}
STUDY_INFER="output_best=0,silhouette_mask=0"

# Study configurations: name and the hocp_train options that differ from the base.
STUDY_CONFIGS=(
  "base|"
  "g_1-5|--g 0.2"
  "g_1-4|--g 0.25"
  "g_1-3|--g 0.3333"
  "g_2-3|--g 0.6667"
  "g_3-4|--g 0.75"
  "N80_d128|--N 80 --d 128"
  "N80_d256|--N 80 --d 256"
  "N80_d512|--N 80 --d 512"
  "N100_d128|--N 100 --d 128"
  "N100_d512|--N 100 --d 512"
  "window_fixed|--window fixed"
  "weights_thr_1|--max-abs-weight 1.0"
  # The two training winners together: the library's training defaults.
  "g_1-3_window_fixed|--g 0.3333 --window fixed"
)
# Three training distances cost three times the training: trained after the other benches.
LATE_CONFIGS=("radii_3|--radii 0.75,1.0,1.25")
# Inference options measured on the base forest (name and --ihf-options).
OPTION_CONFIGS=(
  "k1|iterations=1"
  "k3|iterations=3"
  "fresh|removal=fresh"
  "psi_095_105|psi1=0.95,psi2=1.05"
  "psi_099_101|psi1=0.99,psi2=1.01"
  "psi_090_110|psi1=0.90,psi2=1.10"
  "no_depth_gate|depth_gate=0"
  "output_best|output_best=1"
  "silhouette|silhouette_mask=1"
  "output_best_silhouette|output_best=1,silhouette_mask=1"
  "no_verify|verify=0"
  "stride_4|stride=4"
)

# 1. Dataset.
if [ ! -f "$WORK/lmo_dev/dataset_config.json" ]; then
  log "rendering the LM-O dev dataset"
  "$BIN/hocp_make_dataset" --src "$DATA/lmo" --out "$WORK/lmo_dev"
fi

train_one() { # out model-id extra-args...
  local out=$1 obj=$2; shift 2
  if [ -f "$out" ]; then
    # Reuse it only if it has the window asked for (the last --window, else the library's
    # default, fixed): a forest left from before the defaults moved is not a default forest.
    local want=fixed prev="" a
    for a in "$@"; do [ "$prev" = --window ] && want=$a; prev=$a; done
    grep -qa "\"window\":\"$want\"" "$out" && return 0
    echo "training $out: the forest there was trained with another window than '$want'; move it away"
    return 1
  fi
  mkdir -p "$(dirname "$out")"
  local id; id=$(printf "%06d" "$obj")
  # /usr/bin/time -v (package time) records the peak memory of training.
  local timer=(); [ -x /usr/bin/time ] && timer=(/usr/bin/time -v)
  "${timer[@]}" "$BIN/hocp_train" --model "$DATA/lmo/models/obj_$id.ply" --units mm --threads 1 \
      --out "$out" "$@" > "$out.log" 2>&1 || { echo "training $out failed: see $out.log"; return 1; }
  tail -n 3 "$out.log" | sed "s|^|[$(basename "$(dirname "$out")")/obj $obj] |"
}
export -f train_one

# 2 + 3. Forests, trained JOBS at a time.
FORESTS=${HOCP_FORESTS:-$WORK/forests}
jobs_file=$WORK/train_jobs.txt
: > "$jobs_file"
for obj in "${ALL_OBJECTS[@]}"; do
  echo "$FORESTS/obj_$(printf %06d "$obj").ihf $obj" >> "$jobs_file"
done
for cfg in "${STUDY_CONFIGS[@]}"; do
  name=${cfg%%|*}; args=${cfg#*|}
  for obj in "${STUDY_OBJECTS[@]}"; do
    echo "$WORK/study/$name/obj_$(printf %06d "$obj").ihf $obj $(study_train "$args")" >> "$jobs_file"
  done
done
todo=$(while read -r out _; do [ -f "$out" ] || echo x; done < "$jobs_file" | wc -l)
log "training: $todo of $(wc -l < "$jobs_file") forests to train, $JOBS at a time"
# (xargs -L joins a line that ends in a blank to the next one: strip trailing blanks.)
sed -i 's/[[:space:]]*$//' "$jobs_file"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'train_one "$@"' _ < "$jobs_file"

bench() { # out-dir forests objects methods [ihf-options|-] [overlays]
  local out=$1 forests=$2 objects=$3 methods=$4 opts=${5:-} overlays=${6:-0}
  [ "$opts" = "-" ] && opts=
  [ -f "$out/summary.json" ] && return 0
  # Another run of this script (or a hand-started bench) on the same folder holds the lock.
  if ! mkdir "$out.lock" 2>/dev/null; then
    echo "[bench] $out: skipped, $out.lock exists (another run is writing it; remove the lock if none is)"
    return 0
  fi
  local extra=()
  [ -n "$opts" ] && extra=(--ihf-options "$opts")
  [ "$overlays" != 0 ] && extra+=(--overlays "$overlays")
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$forests" --objects "$objects" --frames tune \
      --methods "$methods" --out "$out" --overwrite "${extra[@]}" > "$out.log" 2>&1 \
      || { echo "bench $out failed: see $out.log"; rmdir "$out.lock"; return 1; }
  rmdir "$out.lock"
  echo "[bench] $out done"
}
export -f bench

# 4. Study and option benches.
study_objs=$(IFS=,; echo "${STUDY_OBJECTS[*]}")
bench_file=$WORK/bench_jobs.txt
: > "$bench_file"
for cfg in "${STUDY_CONFIGS[@]}"; do
  name=${cfg%%|*}
  echo "$WORK/study/$name/bench $WORK/study/$name $study_objs ihf-k0,ihf $STUDY_INFER" >> "$bench_file"
done
for cfg in "${OPTION_CONFIGS[@]}"; do
  name=${cfg%%|*}; opts=${cfg#*|}
  echo "$WORK/options/$name $WORK/study/base $study_objs ihf $STUDY_INFER,$opts" >> "$bench_file"
done
# The library's defaults together: the training winners' forest, the best-scoring iteration.
echo "$WORK/options/defaults $WORK/study/g_1-3_window_fixed $study_objs ihf-k0,ihf output_best=1,silhouette_mask=0" \
  >> "$bench_file"
# The exact weight solver at test time, on the forest whose descriptor needs weights (k = 0
# only: the exact solver takes seconds per crop). Compare with that forest's own ihf-k0.
echo "$WORK/options/solver_exact $WORK/study/weights_thr_1 $study_objs ihf-k0 $STUDY_INFER,solver=exact" >> "$bench_file"
mkdir -p "$WORK/options"
log "study and option benches"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'bench "$@"' _ < "$bench_file"

# 4b. The expensive study configurations, then their benches.
: > "$jobs_file"
: > "$bench_file"
for cfg in "${LATE_CONFIGS[@]}"; do
  name=${cfg%%|*}; args=${cfg#*|}
  for obj in "${STUDY_OBJECTS[@]}"; do
    echo "$WORK/study/$name/obj_$(printf %06d "$obj").ihf $obj $(study_train "$args")" >> "$jobs_file"
  done
  echo "$WORK/study/$name/bench $WORK/study/$name $study_objs ihf-k0,ihf $STUDY_INFER" >> "$bench_file"
done
log "training the late study forests"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'train_one "$@"' _ < "$jobs_file"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'bench "$@"' _ < "$bench_file"

# HOCP_STUDY_ONLY=1 stops here: the intraclass study tables alone (stages 1-4), written into
# doc/results.md. The full run takes hours; the study alone about an hour on two cores.
if [ -n "${HOCP_STUDY_ONLY:-}" ]; then
  log "study tables"
  PY=python3; [ -x /usr/bin/python3 ] && PY=/usr/bin/python3 # Debian's, with matplotlib
  "$PY" scripts/make_results.py "$WORK" --figures doc/figures --report doc/results.md \
      --only patch_size,n_d,iterations,options,solver,defaults
  log "done: the study tables of doc/results.md"
  exit 0
fi

# 5a. The pcl-ppf rotation clustering threshold (12, 20, 30 degrees), chosen on tune frames.
if [ ! -f "$WORK/tune_ppf_rot/summary.json" ]; then
  log "pcl-ppf rotation threshold on the tune frames"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --frames tune --max-targets 120 --jobs "$JOBS" \
      --methods pcl-ppf+icp:rot=12,pcl-ppf+icp:rot=20,pcl-ppf+icp:rot=30 --out "$WORK/tune_ppf_rot" \
      --overwrite > "$WORK/tune_ppf_rot.log" 2>&1
fi

# 5a'. ihf's inference options on the tune frames with the default forests (one run).
if [ ! -f "$WORK/tune_ihf_options/summary.json" ]; then
  log "ihf inference options on the tune frames"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames tune --jobs "$JOBS" \
      --methods ihf,ihf-k0,ihf:output_best=0,ihf:stride=4,ihf:verify=0,ihf:depth_gate=0,ihf:silhouette_mask=1 \
      --out "$WORK/tune_ihf_options" --overwrite > "$WORK/tune_ihf_options.log" 2>&1
fi

# 5a''. The paper's inference and our additions one at a time, on both halves (the tune
# run chooses, the check run reports), and ihf+refine's pool settings on the tune frames.
P0="output_best=0:verify=0:depth_gate=0:ray_correction=0"
PAPER_ROWS="ihf,ihf:ray_correction=1,ihf:$P0,ihf:output_best=0:depth_gate=0:ray_correction=0"
PAPER_ROWS+=",ihf:output_best=0:verify=0:ray_correction=0,ihf:output_best=0:verify=0:depth_gate=0"
PAPER_ROWS+=",ihf:verify=0:depth_gate=0:ray_correction=0,ihf-k0:verify=0:depth_gate=0:ray_correction=0"
for half in tune check; do
  if [ ! -f "$WORK/${half}_paper_rows/summary.json" ]; then
    log "the paper's inference and our additions on the $half frames"
    "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames "$half" --jobs "$JOBS" \
        --methods "$PAPER_ROWS" --out "$WORK/${half}_paper_rows" --overwrite > "$WORK/${half}_paper_rows.log" 2>&1
  fi
done
if [ ! -f "$WORK/tune_refine/summary.json" ]; then
  log "ihf+refine's pool settings on the tune frames"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames tune --max-targets 150 --jobs "$JOBS" \
      --methods ihf,ihf+icp,ihf+refine,ihf+refine:score_tol=0.02,ihf+refine:score_tol=0.05,ihf+refine:seen_weight=0,ihf+refine:seen_weight=1,ihf+refine:pool=12,ihf+refine:pool=48,ihf+refine:turns=0 \
      --out "$WORK/tune_refine" --overwrite > "$WORK/tune_refine.log" 2>&1
fi
# Larger pools (more centres, more rotation modes) on every tune target: do they reach the
# objects seen below half visibility?
if [ ! -f "$WORK/tune_pool_size/summary.json" ]; then
  log "ihf+refine with larger pools on the tune frames"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames tune --jobs "$JOBS" \
      --time-reference ihf+refine \
      --methods ihf+refine,ihf+refine:top_k=10:pool=48,ihf+refine:pool_rotations=6:pool=48,ihf+refine:top_k=10:pool_rotations=6:pool=64 \
      --out "$WORK/tune_pool_size" --overwrite > "$WORK/tune_pool_size.log" 2>&1
fi

# 5a'''. Training on clutter (issue 15). Forests with a cluttered copy of every view
# (occluders hiding up to 70% of the silhouette) and 50 background patches per copy, for
# every object; on the cat (the object with the most translation failures) also the study
# arms: the cluttered copies at all five scales, with and without background patches. The
# tune runs compare them with the default forests; the check run reports.
CLUTTER=$WORK/forests_clutter
ALL_SCALES=1,1.189207,1.414214,1.681793,2
: > "$jobs_file"
for obj in "${ALL_OBJECTS[@]}"; do
  echo "$CLUTTER/bg/obj_$(printf %06d "$obj").ihf $obj --occlusion 0.7 --background-patches 50" >> "$jobs_file"
done
echo "$CLUTTER/occ_all/obj_000006.ihf 6 --occlusion 0.7 --clutter-scales $ALL_SCALES" >> "$jobs_file"
echo "$CLUTTER/bg_all/obj_000006.ihf 6 --occlusion 0.7 --background-patches 50 --clutter-scales $ALL_SCALES" >> "$jobs_file"
# The other seven LM-O objects as occluders of the cat.
others=$(for o in "${ALL_OBJECTS[@]}"; do [ "$o" != 6 ] && printf "%s," "$DATA/lmo/models/obj_$(printf %06d "$o").ply"; done)
echo "$CLUTTER/bgm/obj_000006.ihf 6 --occlusion 0.7 --background-patches 50 --occluder-meshes ${others%,}" >> "$jobs_file"
log "the clutter forests"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'train_one "$@"' _ < "$jobs_file"
if [ ! -f "$WORK/tune_clutter_cat/summary.json" ]; then
  log "clutter study arms on the cat, tune frames"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames tune --objects 6 --jobs "$JOBS" \
      --methods "ihf,ihf:forests=$CLUTTER/occ_all,ihf:forests=$CLUTTER/bg_all,ihf:forests=$CLUTTER/bg,ihf:forests=$CLUTTER/bg:foreground_mask=0.5,ihf:forests=$CLUTTER/bgm,ihf+refine,ihf+refine:forests=$CLUTTER/bg_all,ihf+refine:forests=$CLUTTER/bg,ihf+refine:forests=$CLUTTER/bgm" \
      --out "$WORK/tune_clutter_cat" --overwrite > "$WORK/tune_clutter_cat.log" 2>&1
fi
for half in tune check; do
  if [ ! -f "$WORK/${half}_clutter/summary.json" ]; then
    log "clutter forests against the default ones, $half frames"
    "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames "$half" --jobs "$JOBS" \
        --methods "ihf,ihf:forests=$CLUTTER/bg,ihf:forests=$CLUTTER/bg:foreground_mask=0.5,ihf+icp,ihf+icp:forests=$CLUTTER/bg,ihf+refine,ihf+refine:forests=$CLUTTER/bg,ihf+refine:forests=$CLUTTER/bg:foreground_mask=0.5" \
        --out "$WORK/${half}_clutter" --overwrite > "$WORK/${half}_clutter.log" 2>&1
  fi
done

# 5b. The paper's configuration forests (g = 1/2, the paper window, all seven rolls).
PAPER_FORESTS=${HOCP_PAPER_FORESTS:-$WORK/forests_paper}
: > "$jobs_file"
for obj in "${ALL_OBJECTS[@]}"; do
  echo "$PAPER_FORESTS/obj_$(printf %06d "$obj").ihf $obj --g 0.5 --window paper" >> "$jobs_file"
done
log "the paper's configuration forests"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'train_one "$@"' _ < "$jobs_file"

# 5b'. The training defaults against the paper's on the tune frames: all objects, and on the
# study objects each change alone (g = 1/3 with the paper window, g = 1/2 with the fixed one).
: > "$jobs_file"
for obj in "${STUDY_OBJECTS[@]}"; do
  echo "$WORK/forests_g13_paperwin/obj_$(printf %06d "$obj").ihf $obj --g 0.3333 --window paper" >> "$jobs_file"
  echo "$WORK/forests_g12_fixed/obj_$(printf %06d "$obj").ihf $obj --g 0.5 --window fixed" >> "$jobs_file"
done
log "the single-change training arms"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'train_one "$@"' _ < "$jobs_file"
if [ ! -f "$WORK/tune_paper_forests/summary.json" ]; then
  log "the training defaults against the paper's, tune frames"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames tune --jobs 1 --time-reference ihf \
      --methods "ihf,ihf:forests=$PAPER_FORESTS" --out "$WORK/tune_paper_forests" --overwrite \
      > "$WORK/tune_paper_forests.log" 2>&1
fi
if [ ! -f "$WORK/tune_g_window/summary.json" ]; then
  log "g and the window one at a time, tune frames"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames tune --objects "$study_objs" --jobs 1 \
      --time-reference ihf --out "$WORK/tune_g_window" --overwrite \
      --methods "ihf,ihf:forests=$PAPER_FORESTS,ihf:forests=$WORK/forests_g13_paperwin,ihf:forests=$WORK/forests_g12_fixed" \
      > "$WORK/tune_g_window.log" 2>&1
fi

# 5b''. The paper's farthest-member r_max (each patch's shells from its farthest member)
# against the default fixed one, on the study objects, at the training defaults otherwise:
# the tune run chooses, the check run reports.
: > "$jobs_file"
for obj in "${STUDY_OBJECTS[@]}"; do
  echo "$WORK/forests_farthest/obj_$(printf %06d "$obj").ihf $obj --r-max farthest" >> "$jobs_file"
done
log "the farthest-member r_max forests"
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 bash -c 'train_one "$@"' _ < "$jobs_file"
for half in tune check; do
  if [ ! -f "$WORK/${half}_farthest/summary.json" ]; then
    log "the farthest-member r_max, $half frames"
    "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames "$half" --objects "$study_objs" \
        --jobs 1 --time-reference ihf --out "$WORK/${half}_farthest" --overwrite \
        --methods "ihf,ihf:forests=$WORK/forests_farthest,ihf+refine,ihf+refine:forests=$WORK/forests_farthest" \
        > "$WORK/${half}_farthest.log" 2>&1
  fi
done

# 5c. The headline, interleaved per target, JOBS targets at a time (each estimate on one
# core), on the check frames. Every method is costly to run on every target (PPF takes up
# to a minute a target), so: every method (with the cheaper baseline settings of earlier
# reports and the paper's whole configuration as extra rows) on shard 0 of 4, the
# headline methods on shards 1-3, and the headline table from all four shards on the
# methods they share (hocp_bench --merge --methods). A stopped shard continues (--resume).
CHECK_METHODS=ihf-k0,ihf,ihf+icp,ihf+refine,icp,pcl-ppf,pcl-ppf+icp,pcl-ppf+refine,cv-ppf,cv-ppf+icp,cv-ppf+pcl-icp,fpfh-sac+icp
CHECK_METHODS+=,pcl-ppf+icp:cap=400:rot=30,cv-ppf:step=0.08,cv-ppf+icp:step=0.08:icp_scene=crop,fpfh-sac+icp:maxcorr=1:randomness=3
CHECK_METHODS+=,ihf-k0:forests=$PAPER_FORESTS:$P0,ihf:forests=$PAPER_FORESTS:$P0
HEADLINE_METHODS=ihf,ihf+icp,ihf+refine,icp,pcl-ppf+icp,pcl-ppf+icp:cap=400:rot=30
check_run() { # out dataset methods [hocp_bench options...]
  [ -f "$1/summary.json" ] && return 0
  local out=$1 data=$2 methods=$3 resume=()
  shift 3
  [ -f "$out/.hocp_bench.partial/progress.jsonl" ] && resume=(--resume)
  "$BIN/hocp_bench" --dataset "$data" --forests "$FORESTS" --frames check --jobs "$JOBS" --time-reference ihf \
      --methods "$methods" --overlays 6 --out "$out" --overwrite "${resume[@]}" "$@" >> "$out.log" 2>&1 \
      || { echo "bench $out failed: see $out.log"; return 1; }
}
headline() { # work-subfolder dataset
  local w=$WORK/$1
  log "the headline on $2: every method on shard 0 of 4 of the check targets"
  check_run "$w/shards/s0" "$2" "$CHECK_METHODS" --shard 0/4
  for s in 1 2 3; do
    log "the headline on $2: the headline methods on shard $s of 4"
    check_run "$w/shards/s$s" "$2" "$HEADLINE_METHODS" --shard "$s/4"
  done
  [ -f "$w/summary.json" ] || "$BIN/hocp_bench" --merge "$w" "$w"/shards/s{0,1,2,3} --methods "$HEADLINE_METHODS"
  ln -sfn "$w/shards/s0" "$WORK/$1_all_methods"
}
headline check "$WORK/lmo_dev"
# Where the time goes: the stages the methods report, on every check target.
log "the stage breakdown on the check frames"
check_run "$WORK/check_stages" "$WORK/lmo_dev" ihf,ihf+icp,ihf+refine,pcl-ppf+icp:cap=400:rot=30
# The forest pass made faster (issue 16). Three builds: the one before the speed work
# (bd218ae), the last one whose every speed-up is exact (b2a8b9a), and this one, whose
# mean shift is vectorised (not exact). The older two are built in worktrees. Each run is
# one job, one after the other: run them on an otherwise idle machine, the times are
# compared.
build_at() { # commit -> prints the path of its hocp_bench
  local src=$WORK/build_$1
  [ -d "$src" ] || git worktree add -f "$src" "$1" > /dev/null
  cmake -S "$src" -B "$src/build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
  ninja -C "$src/build" hocp_bench > /dev/null
  echo "$src/build/bin/hocp_bench"
}
speed_run() { # out binary frames methods [hocp_bench options...]
  [ -f "$WORK/$1/summary.json" ] && return 0
  log "speed: $1"
  local out=$1 bin=$2 frames=$3 methods=$4
  shift 4
  "$bin" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames "$frames" --jobs 1 --methods "$methods" \
      --out "$WORK/$out" --overwrite "$@" > "$WORK/$out.log" 2>&1
}
SPEED_METHODS=ihf-k0,ihf,ihf+refine,ihf:threads=2,ihf+refine:threads=2
TUNE_SPEED_METHODS="ihf,ihf:converge_fraction=0.01,ihf:converge_fraction=0.03,ihf:converge_fraction=0.1,ihf:iterations=3,ihf:stride=8,ihf+refine,ihf+refine:converge_fraction=0.03,ihf+refine:iterations=3,ihf+refine:stride=8"
if [ ! -f "$WORK/speed_base/summary.json" ] || [ ! -f "$WORK/speed_new/summary.json" ] ||
   [ ! -f "$WORK/speed_exact/summary.json" ] || [ ! -f "$WORK/tune_speed/summary.json" ]; then
  BEFORE_BIN=$(build_at bd218ae)
  EXACT_BIN=$(build_at b2a8b9a)
  speed_run speed_base "$BEFORE_BIN" check ihf-k0,ihf,ihf+refine
  speed_run speed_new "$EXACT_BIN" check "$SPEED_METHODS"
  speed_run speed_exact "$EXACT_BIN" check "$SPEED_METHODS"
  speed_run tune_speed "$EXACT_BIN" tune "$TUNE_SPEED_METHODS"
fi
speed_run speed_ms "$BIN/hocp_bench" check "$SPEED_METHODS"
speed_run tune_ms "$BIN/hocp_bench" tune ihf,ihf+refine
# estimate() as named stages (issue 17): the build before (2eb07b1) against aa07648,
# alternating, twice; the poses must be bit for bit the same.
if [ ! -f "$WORK/refactor_after_2/summary.json" ]; then
  REFACTOR_BEFORE=$(build_at 2eb07b1)
  REFACTOR_AFTER=$(build_at aa07648)
  for n in 1 2; do
    speed_run "refactor_before_$n" "$REFACTOR_BEFORE" check ihf-k0,ihf,ihf+refine
    speed_run "refactor_after_$n" "$REFACTOR_AFTER" check ihf-k0,ihf,ihf+refine
  done
fi
# The default forests' training cost, for make_results.py's training_cost_retrained (the
# forests of stage 2, timed by train_one).
[ -e "$WORK/forests_retrained" ] || ln -s "$FORESTS" "$WORK/forests_retrained"
if [ ! -f "$WORK/check_ppf_ratio/summary.json" ]; then
  log "ihf against the fair PPF baselines' time (can and driller, every second check target)"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames check --objects 5,8 --shard 0/2 \
      --jobs 1 --time-reference ihf --methods ihf,pcl-ppf,cv-ppf --out "$WORK/check_ppf_ratio" --overwrite \
      > "$WORK/check_ppf_ratio.log" 2>&1
fi
# The runs of issue 14 below were made before the pool's score used the box's extent
# (OcclusionScoreOptions::box_margin, the section after them): they keep to that.
NO_BOX=(--box-margin -1)
# Depth seeds (issue 14): chosen on the tune frames, reported on the check frames. They ran
# before the iterations were held back (below), so they run with --ihf-options
# iterate_below=0 (every iteration on every target, as then). The
# runs of doc/results.md were made before ihf+refine seeded by default, so there its plain
# name is the pool without seeds; here the same configurations are named explicitly: U is
# that pool, A the seeds voted always (seed_below=0), with 3 hypotheses a seed as then.
U=ihf+refine:depth_seeds=0
A=ihf+refine:seed_below=0
S=$A:seed_hypotheses=10 # the seeded default, voted always
speed_run tune_depth_seeds_count "$BIN/hocp_bench" tune \
  "$U,$A:seed_hypotheses=3,$A:seed_hypotheses=3:iterations=1,$A:seed_hypotheses=3:iterations=0,$A:seed_hypotheses=6,$A:seed_hypotheses=3:seed_step=1.25,$A:depth_seeds=2:seed_hypotheses=6" --ihf-options iterate_below=0 "${NO_BOX[@]}"
speed_run tune_depth_seeds "$BIN/hocp_bench" tune \
  "$U,$A:seed_hypotheses=6,$A:seed_hypotheses=6:seen_weight=0.35,$A:seed_hypotheses=6:seen_weight=0.25,$S,$A:seed_hypotheses=6:seed_step=1.25,$A:seed_hypotheses=6:pool=32" --ihf-options iterate_below=0 "${NO_BOX[@]}"
speed_run tune_depth_seeds_cost "$BIN/hocp_bench" tune \
  "$U,$S,$S:verify=0,$S:pool_rotations=2,$S:top_k=3,$S:iterations=2,$S:converge_fraction=0.1,$S:pool=16" --ihf-options iterate_below=0 "${NO_BOX[@]}"
speed_run tune_seed_below "$BIN/hocp_bench" tune "$U,$A,ihf+refine,ihf+refine:seed_below=0.7,ihf+refine:seed_below=0.5" --ihf-options iterate_below=0 "${NO_BOX[@]}"
check_run "$WORK/check_depth_seeds" "$WORK/lmo_dev" "ihf,$A,$U,$A:verify=0,pcl-ppf+icp,pcl-ppf+icp:cap=400:rot=30" --ihf-options iterate_below=0 "${NO_BOX[@]}"
speed_run check_depth_seeds_quiet "$BIN/hocp_bench" check "ihf-k0,ihf,$A,$U,$A:iterations=0" --ihf-options iterate_below=0 "${NO_BOX[@]}"
speed_run check_seed_below "$BIN/hocp_bench" check "ihf-k0,ihf,ihf+refine,$A,$U,ihf+refine:iterations=0" --ihf-options iterate_below=0 "${NO_BOX[@]}"
# The refinement iterations held back until iteration 0's refined pool scores low
# (IhfOptions::iterate_below, issue 14): the threshold chosen on the tune frames, then the
# check frames quiet (the ihf methods, one job) and against the fair PPF (2 jobs).
I=ihf+refine:iterate_below=0 # every iteration on every target (the default before)
speed_run tune_iterate_below "$BIN/hocp_bench" tune \
  "$I,ihf+refine,ihf+refine:iterate_below=0.5,ihf+refine:iterate_below=0.7,ihf+refine:iterate_below=0.8,ihf+refine:iterations=0:depth_seeds=0" "${NO_BOX[@]}"
# With the iterations held back, more seeds cost only the low-scoring targets' time: tried.
speed_run tune_more_seeds "$BIN/hocp_bench" tune \
  "ihf+refine,ihf+refine:depth_seeds=2,ihf+refine:depth_seeds=3:seed_step=0.5,ihf+refine:depth_seeds=3:seed_step=0.5:pool=40,ihf+refine:depth_seeds=4:seed_step=0.5:seed_hypotheses=6:pool=40,ihf+refine:depth_seeds=2:seed_step=0.75:pool=32" "${NO_BOX[@]}"
speed_run check_iterate_below_quiet "$BIN/hocp_bench" check "ihf-k0,ihf,ihf+refine,$I" "${NO_BOX[@]}"
check_run "$WORK/check_iterate_below" "$WORK/lmo_dev" "ihf,ihf+refine,$I,pcl-ppf+icp" "${NO_BOX[@]}"
# What the box says of the object's extent, in the pool's score (OcclusionScoreOptions::
# box_margin, issue 14): hocp_bench tells the +refine methods how its boxes are made
# (--box-margin, by default the 0.1 they are made with); box_margin=-1 is the score before.
# Its weight chosen on the tune frames, then more seeds and thresholds with it; reported on
# the check frames against the score before and the fair PPF (2 jobs).
speed_run tune_box_fit "$BIN/hocp_bench" tune \
  "ihf+refine:box_margin=-1,ihf+refine,ihf+refine:box_weight=1,ihf+refine:box_weight=0.25"
speed_run tune_box_fit_seeds "$BIN/hocp_bench" tune \
  "ihf+refine,ihf+refine:depth_seeds=3:seed_step=0.5:pool=40,ihf+refine:depth_seeds=2:pool=32,ihf+refine:seed_below=0.7:iterate_below=0.7"
# (These four ran before the tilted starts below; run again, their ihf+refine rows include
# them, which changes only targets whose pool scores below 0.6.)
speed_run check_box_fit_quiet "$BIN/hocp_bench" check "ihf-k0,ihf,ihf+refine,ihf+refine:box_margin=-1"
check_run "$WORK/check_box_fit" "$WORK/lmo_dev" "ihf,ihf+refine,ihf+refine:box_margin=-1,pcl-ppf+icp"
# Tilted starts for a pool that still fits badly (PoolOptions::tilt_below, issue 14): chosen
# on the tune frames, reported on the check frames against the pool without them, the
# default before the box's extent, and the fair PPF (2 jobs).
speed_run tune_tilts "$BIN/hocp_bench" tune \
  "ihf+refine:tilt_below=0,ihf+refine,ihf+refine:tilt_deg=30,ihf+refine:tilt_members=3,ihf+refine:tilt_below=0.5"
speed_run check_tilts_quiet "$BIN/hocp_bench" check "ihf-k0,ihf,ihf+refine,ihf+refine:tilt_below=0"
check_run "$WORK/check_tilts" "$WORK/lmo_dev" "ihf,ihf+refine,ihf+refine:tilt_below=0,ihf+refine:tilt_below=0:box_margin=-1,pcl-ppf+icp"
# Box-fitted starts for a pool that still fits badly (PoolOptions::box_below, issue 14): the
# rotations of its members and their turns, started where the box says the object is.
# Chosen on the tune frames, reported on the check frames against the pool without them
# and the fair PPF (2 jobs).
speed_run tune_box_starts "$BIN/hocp_bench" tune \
  "ihf+refine:box_below=0,ihf+refine,ihf+refine:box_members=8,ihf+refine:box_members=16,ihf+refine:box_members=32,ihf+refine:box_below=0.7,ihf+refine:tilt_below=0"
speed_run check_box_starts_quiet "$BIN/hocp_bench" check "ihf-k0,ihf,ihf+refine,ihf+refine:box_below=0"
check_run "$WORK/check_box_starts" "$WORK/lmo_dev" "ihf,ihf+refine,ihf+refine:box_below=0,pcl-ppf+icp"
# Every method at today's defaults in one interleaved run (issue 14's "done when").
check_run "$WORK/check_box_starts_all" "$WORK/lmo_dev" "ihf-k0,ihf,ihf+icp,ihf+refine,icp,pcl-ppf+icp,pcl-ppf+refine"

# Without a box (issue 19): the localization task against whole-scene PPF (doc/detection.md;
# 20 check targets: whole-scene PPF takes 40 s median per target), and the detector's false
# instances on scenes rendered with the ape alone, beside distractors and on the plain table.
if [ ! -f "$WORK/check_localization/summary.json" ]; then
  log "the localization task: detect against whole-scene PPF"
  "$BIN/hocp_bench" --dataset "$WORK/lmo_dev" --forests "$FORESTS" --frames check --max-targets 20 \
      --task localization --jobs "$JOBS" --time-reference detect --methods detect,pcl-ppf+icp,cv-ppf \
      --out "$WORK/check_localization" --overwrite > "$WORK/check_localization.log" 2>&1
fi
[ -f "$WORK/calibration.json" ] || # the confidence's calibration, fitted on the tune frames
  "$BIN/hocp_detect" --forests "$FORESTS" --dataset "$WORK/lmo_dev" --frames tune --out "$WORK/detect_tune" \
      --fit-calibration "$WORK/calibration.json" > "$WORK/detect_tune.log" 2>&1
for v in "lmo_ape_only 6" "lmo_ape_only_plain 0"; do
  set -- $v
  [ -f "$WORK/$1/dataset_config.json" ] ||
    "$BIN/hocp_make_dataset" --src "$DATA/lmo" --out "$WORK/$1" --objects 1 --distractors "$2" --quiet
  [ -f "$WORK/detect_$1/summary.json" ] ||
    "$BIN/hocp_detect" --forests "$FORESTS" --dataset "$WORK/$1" --frames check --out "$WORK/detect_$1" \
        --calibration "$WORK/calibration.json" > "$WORK/detect_$1.log" 2>&1
done

# The plain scene (no distractors): the protocol variant of benchmark.md.
if [ ! -f "$WORK/lmo_dev_plain/dataset_config.json" ]; then
  "$BIN/hocp_make_dataset" --src "$DATA/lmo" --out "$WORK/lmo_dev_plain" --distractors 0
fi
headline check_plain "$WORK/lmo_dev_plain"

# 6. Real scan.
if [ -f scripts/milk_experiment.sh ] && [ ! -f "$WORK/milk/milk_results.md" ]; then
  log "real-scan experiment (pcl_milk)"
  HOCP_BIN=$BIN bash scripts/milk_experiment.sh "$WORK/milk"
fi

# 7. Tables and figures.
log "tables and figures"
PY=python3; [ -x /usr/bin/python3 ] && PY=/usr/bin/python3 # Debian's, with matplotlib
"$PY" scripts/make_results.py "$WORK" --forests "$FORESTS" --figures doc/figures --report doc/results.md
"$PY" scripts/make_results.py "$WORK" --forests "$FORESTS" --figures doc/figures --report doc/detection.md \
    --only check_localization,check_localization_objects
log "done: $WORK/results_tables.md"
