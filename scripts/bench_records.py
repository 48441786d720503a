#!/usr/bin/env python3
"""The benchmark's figures from hocp_bench's full-precision records (records.jsonl).

Every table of doc/results.md is computed here, with the definitions of hocp_bench's own
summary.json (eval/src/report.cpp, metrics.cpp): correct iff error <= z * diameter (ADD, or
ADI for symmetric objects; a failed target is wrong); the PR curve pools the first
pr_top_k hypotheses of each target, sorted by decreasing score, hypotheses of equal score
accepted together, each target matched once; F1 is its maximum; times are percentiles with
linear interpolation. No figure is read from a log line.

    python3 scripts/bench_records.py verify DIR   # recompute DIR/summary.json from the records

`verify` exits 1 naming the first figure that differs (the test of doc/eval.md runs it).
"""
import json
import math
import os
import sys

VISIBILITY_BINS = ["lt0.5", "0.5-0.8", "ge0.8"]
TUNE_CHECK_BOUNDARY = 300  # image ids below are tune frames, the others check frames


def load(folder):
    """(run, {method: [record, ...]}) of a hocp_bench output folder, records by target index."""
    with open(os.path.join(folder, "run.json")) as f:
        run = json.load(f)
    by_method = {m: [] for m in run["methods"]}
    with open(os.path.join(folder, "records.jsonl")) as f:
        for line in f:
            if line.strip():
                r = json.loads(line)
                by_method.setdefault(r["method"], []).append(r)
    for recs in by_method.values():
        recs.sort(key=lambda r: r["index"])
    return run, by_method


def error(r):
    """The pose error in metres; +inf for a failed target."""
    return r["error_m"] if r["ok"] and r["error_m"] is not None else math.inf


def correct(r, z):
    return error(r) <= z * r["diameter"]


def visibility_bin(v):
    return "lt0.5" if v < 0.5 else "0.5-0.8" if v < 0.8 else "ge0.8"


def percentile(values, q):
    if not values:
        return math.nan
    v = sorted(values)
    pos = q / 100.0 * (len(v) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (pos - lo) * (v[hi] - v[lo])


def score(v):
    """A score that is not a number (null in the records) ranks as 0, as in report.cpp."""
    return v if v is not None and math.isfinite(v) else 0.0


def pr_curve(records, top_k=1, z=0.08):
    """[(score, precision, recall)] and the maximum F1, as eval::prCurve."""
    hyps = []
    for i, r in enumerate(records):
        if not r["ok"]:
            continue
        k = min(max(top_k, 1), len(r["hypotheses"]))
        if k == 0:
            hyps.append((score(r["score"]), i, correct(r, z)))
        for h in r["hypotheses"][:k]:
            e = h["error_m"] if h["error_m"] is not None else math.inf
            hyps.append((score(h["score"]), i, e <= z * r["diameter"]))
    hyps.sort(key=lambda h: -h[0])  # stable, as std::stable_sort
    n = len(records)
    points, best = [], 0.0
    matched, accepted, tp, i = set(), 0, 0, 0
    while n and i < len(hyps):
        j = i
        while j < len(hyps) and hyps[j][0] == hyps[i][0]:
            accepted += 1
            if hyps[j][2] and hyps[j][1] not in matched:
                matched.add(hyps[j][1])
                tp += 1
            j += 1
        p, rc = tp / accepted, tp / n
        points.append((hyps[i][0], p, rc))
        f1 = 2 * p * rc / (p + rc) if p + rc > 0 else 0.0
        best = max(best, f1)
        i = j
    return points, best


def stats(records, top_k=1):
    """The keys of summary.json's per-method statistics."""
    n = len(records)
    ms = [1000.0 * r["seconds"] for r in records]
    return {"targets": n,
            "recall_0.10": sum(correct(r, 0.10) for r in records) / n if n else 0.0,
            "recall_0.08": sum(correct(r, 0.08) for r in records) / n if n else 0.0,
            "f1_0.08": pr_curve(records, top_k)[1],
            "ms_median": percentile(ms, 50),
            "ms_p90": percentile(ms, 90)}


def by_visibility(records, top_k=1):
    return {b: stats([r for r in records if visibility_bin(r["visib_fract"]) == b], top_k)
            for b in VISIBILITY_BINS}


def time_ratio_median(records, reference):
    ref = {r["index"]: r["seconds"] for r in reference}
    ratios = [r["seconds"] / ref[r["index"]] for r in records if ref.get(r["index"], 0) > 0]
    return percentile(ratios, 50)


def paired(records, base, z=0.10):
    """(right here and wrong in base, the reverse, two-sided sign-test p) over shared targets."""
    b = {r["index"]: r for r in base}
    wins = sum(1 for r in records if r["index"] in b and correct(r, z) and not correct(b[r["index"]], z))
    losses = sum(1 for r in records if r["index"] in b and not correct(r, z) and correct(b[r["index"]], z))
    return wins, losses, sign_test(wins, losses)


def sign_test(wins, losses):
    n = wins + losses
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(min(wins, losses) + 1)) / 2 ** n)


def frames(records, half):
    """The records of the tune (image id < 300) or check frames; 'all' keeps every one."""
    if half == "tune":
        return [r for r in records if r["im_id"] < TUNE_CHECK_BOUNDARY]
    if half == "check":
        return [r for r in records if r["im_id"] >= TUNE_CHECK_BOUNDARY]
    return list(records)


def depth_range(records, lo_mm, hi_mm):
    """Targets whose ground-truth depth (z of the translation) is within [lo, hi] mm."""
    return [r for r in records if lo_mm <= 1000.0 * r["gt_pose"][11] <= hi_mm]


def _same(a, b):
    if a is None or (isinstance(a, float) and math.isnan(a)):
        return b is None or (isinstance(b, float) and math.isnan(b))
    if b is None:
        return False
    return a == b if isinstance(a, int) and isinstance(b, int) else abs(a - b) <= 1e-12 * max(1.0, abs(a))


def verify(folder):
    """Recomputes summary.json from the records; returns the list of figures that differ."""
    run, by_method = load(folder)
    with open(os.path.join(folder, "summary.json")) as f:
        summary = json.load(f)
    top_k = run["pr_top_k"]
    ref = by_method.get(run["time_reference"]) if run["time_reference"] else None
    diffs = []
    for m, recs in by_method.items():
        s = summary["methods"][m]
        mine = stats(recs, top_k)
        mine["failures"] = sum(not r["ok"] for r in recs)
        mine["time_ratio_median"] = time_ratio_median(recs, ref) if ref is not None else math.nan
        for key, v in mine.items():
            if not _same(v, s[key]):
                diffs.append(f"{m} {key}: records give {v}, summary.json has {s[key]}")
        for b, bs in by_visibility(recs, top_k).items():
            for key, v in bs.items():
                if not _same(v, s["by_visibility"][b][key]):
                    diffs.append(f"{m} {b} {key}: records give {v}, summary.json has {s['by_visibility'][b][key]}")
    return diffs


def main(argv):
    if len(argv) != 3 or argv[1] != "verify":
        print(__doc__.strip().splitlines()[0])
        print("usage: bench_records.py verify DIR")
        return 2
    diffs = verify(argv[2])
    for d in diffs:
        print("differs:", d)
    if not diffs:
        print(f"{argv[2]}: every figure of summary.json follows from records.jsonl")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
