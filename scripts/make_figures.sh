#!/usr/bin/env bash
# Regenerates the tools' figures in doc/figures from the current build, each with the
# command doc/registration.md shows beside it, and prints what each tool printed (the
# numbers the text quotes):
#   hocp_view_demo.png   hocp_view --demo (the demo object, seed-2 scene, a quick forest)
#   driller_overlay.png  hocp_register on the LM-O benchmark render, scene 2 image 102
#   compare_milk.png     hocp_compare on PCL's milk-carton scene (every method: all.png)
# usage: scripts/make_figures.sh [WORK]   (default /tmp/hocp_figures)
#   HOCP_FORESTS=DIR  reuse a trained driller forest DIR/obj_000008.ihf (else it is trained
#                     at the defaults: 3-5 CPU minutes); HOCP_BIN (default build/bin).
# Needs the build, ../shared/data, and xvfb-run for the screenshot.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${HOCP_BIN:-build/bin}
DATA=../shared/data
WORK=${1:-/tmp/hocp_figures}
FIG=doc/figures
mkdir -p "$WORK"
log() { echo "[make_figures $(date +%H:%M:%S)] $*"; }
# A figure replaces the old one only once it is complete.
install_figure() { cp "$1" "$FIG/.$2.tmp" && mv "$FIG/.$2.tmp" "$FIG/$2"; log "wrote $FIG/$2"; }

log "1/3 hocp_view --demo (trains a quick forest, about a minute)"
xvfb-run -a "$BIN/hocp_view" --demo --screenshot "$WORK/hocp_view_demo.png" --overwrite | tee "$WORK/hocp_view_demo.txt"
install_figure "$WORK/hocp_view_demo.png" hocp_view_demo.png

log "2/3 hocp_register on the LM-O render (the driller)"
[ -f "$WORK/lmo/camera.json" ] || "$BIN/hocp_make_dataset" --src "$DATA/lmo" --out "$WORK/lmo" --quiet --overwrite
FOREST=${HOCP_FORESTS:-$WORK/forests}/obj_000008.ihf
if [ ! -f "$FOREST" ]; then
  mkdir -p "$(dirname "$FOREST")"
  "$BIN/hocp_train" --model "$DATA/lmo/models/obj_000008.ply" --units mm --out "$FOREST" > "$WORK/train_driller.log"
  tail -2 "$WORK/train_driller.log"
fi
"$BIN/hocp_register" --forest "$FOREST" --depth "$WORK/lmo/test/000002/depth/000102.png" \
    --camera "$WORK/lmo/camera.json" --box 447,94,62,130 --overlay "$WORK/driller_overlay.png" \
    --json "$WORK/driller.json" --overwrite | tee "$WORK/driller.txt"
install_figure "$WORK/driller_overlay.png" driller_overlay.png

log "3/3 hocp_compare on the milk-carton scene (every method, about a minute)"
"$BIN/hocp_compare" --scene "$DATA/pcl_milk/milk_cartoon_all_small_clorox.pcd" \
    --model "$DATA/pcl_milk/milk_model_frame.pcd" --box 215,55,130,210 \
    --gt 0.9688794141,-0.1197122098,0.2166602590,-0.1168268333,-0.9928086356,-0.0261247812,0.2182296314,0.0000000307,-0.9758974475,-0.1589655619,-0.2124980821,0.0421253694 \
    --out "$WORK/milk" --overwrite | tee "$WORK/compare_milk.txt"
install_figure "$WORK/milk/all.png" compare_milk.png
log "done: the tools' output is in $WORK/*.txt"
