#!/usr/bin/env python3
"""Detection without a box against the boxed methods, target by target: for each method
of a hocp_bench folder, the check targets the detector's localization finds (its records'
"found", hocp_detect's definition) that the boxed method gets wrong (recall_0.10, the
benchmark's definition), the reverse, and the two-sided sign test.

    /usr/bin/python3 scripts/detection_pairs.py DETECT_OUT BENCH_OUT [method ...]
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_records  # noqa: E402


def found_targets(folder):
    """{(scene, image, object, instance): found} of a hocp_detect --dataset folder's targets."""
    out = {}
    with open(os.path.join(folder, "records.jsonl")) as f:
        for line in f:
            if not line.strip():
                continue
            image = json.loads(line)
            for i, t in enumerate(image["truth"]):
                if t["visib_fract"] >= 0.1:
                    out[(image["scene_id"], image["im_id"], t["obj_id"], i)] = t["found"]
    return out


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    found = found_targets(argv[1])
    _, by_method = bench_records.load(argv[2])
    methods = argv[3:] or list(by_method)
    print("| boxed method | targets in both | boxed recall_0.10 | detection recall_0.10 | "
          "detection right / boxed right (sign test) |")
    print("|---|---|---|---|---|")
    for m in methods:
        recs = [r for r in by_method[m] if (r["scene_id"], r["im_id"], r["obj_id"], r["instance"]) in found]
        keys = [(r["scene_id"], r["im_id"], r["obj_id"], r["instance"]) for r in recs]
        boxed = [bench_records.correct(r, 0.10) for r in recs]
        det = [found[k] for k in keys]
        wins = sum(1 for d, b in zip(det, boxed) if d and not b)
        losses = sum(1 for d, b in zip(det, boxed) if b and not d)
        p = bench_records.sign_test(wins, losses)
        print("| %s | %d | %.3f | %.3f | %d / %d (p %s) |" % (m, len(recs), sum(boxed) / len(recs), sum(det) / len(recs),
                                                            wins, losses, "< 0.001" if p < 0.001 else "%.2f" % p))


if __name__ == "__main__":
    main(sys.argv)
