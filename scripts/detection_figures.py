#!/usr/bin/env python3
"""The figures of doc/detection.md from a `hocp_detect --dataset` summary: the reliability
diagram of the calibrated confidence and the detection task's precision and recall by
threshold. Every number is summary.json's (computed by hocp_detect from its records).

    /usr/bin/python3 scripts/detection_figures.py OUT/summary.json doc/figures/detection_check.png
"""
import json
import os
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: detection_figures.py SUMMARY.json OUT.png")
    with open(sys.argv[1]) as f:
        s = json.load(f)
    fig, (rel, pr) = plt.subplots(1, 2, figsize=(10, 4.2))
    bins = [b for b in s.get("reliability", []) if b["count"] > 0]
    if bins:
        rel.plot([0, 1], [0, 1], color="0.6", lw=1, label="perfect calibration")
        rel.plot([b["predicted"] for b in bins], [b["observed"] for b in bins], "o-", label="check frames")
        for b in bins:
            rel.annotate(str(b["count"]), (b["predicted"], b["observed"]), textcoords="offset points",
                         xytext=(4, -10), fontsize=7)
        rel.set_title("reliability (numbers: instances per bin)")
    else:
        rel.set_title("no calibration: no reliability diagram")
    rel.set_xlabel("predicted probability of a correct pose")
    rel.set_ylabel("observed fraction correct")
    rel.set_xlim(0, 1)
    rel.set_ylim(0, 1)
    rel.legend(loc="upper left", fontsize=8)
    curve = s["detection_curve"]
    pr.plot([c["threshold"] for c in curve], [c["precision"] for c in curve], label="precision")
    pr.plot([c["threshold"] for c in curve], [c["recall"] for c in curve], label="recall")
    t = s["detection"]["min_confidence"]
    pr.axvline(t, color="0.5", ls="--", lw=1, label="default threshold %.2f" % t)
    pr.set_xlabel("confidence threshold")
    pr.set_title("detection: %d images, %d targets, %s frames" % (s["images"], s["targets"], s["frames"]))
    pr.set_ylim(0, 1.02)
    pr.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    out = sys.argv[2]
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=os.path.dirname(os.path.abspath(out)))
    os.close(fd)
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, out)
    print("figure:", out)


if __name__ == "__main__":
    main()
