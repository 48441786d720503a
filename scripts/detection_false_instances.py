#!/usr/bin/env python3
"""False instances of hocp_detect --dataset runs, from their records: per folder, the
instances at or above a confidence whose object is not in the image at all (an absent
object: a scene rendered without it), those of a present object that match none of its
annotated instances (ADD/ADI > 0.1 of the diameter), and the right ones. (A second
estimate of one annotated instance counts as right here; hocp_detect's summary, which
matches one to one, gives the detection task's false count.)

    /usr/bin/python3 scripts/detection_false_instances.py THRESHOLD DETECT_OUT [DETECT_OUT ...]
"""
import collections
import json
import os
import sys


def count(folder, threshold):
    """(images, right, wrong pose of a present object, absent objects' instances by obj_id)."""
    images = right = wrong = 0
    absent = collections.Counter()
    with open(os.path.join(folder, "records.jsonl")) as f:
        for line in f:
            if not line.strip():
                continue
            image = json.loads(line)
            images += 1
            present = {t["obj_id"] for t in image["truth"]}
            for e in image["estimates"]:
                if e["confidence"] < threshold:
                    continue
                if e["obj_id"] not in present:
                    absent[e["obj_id"]] += 1
                elif any(x is not None and x <= 0.1 for x in e["errors"]):
                    right += 1
                else:
                    wrong += 1
    return images, right, wrong, absent


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    threshold = float(argv[1])
    print(f"| run | images | instances >= {threshold:g}: right | wrong pose of a present object | "
          "of an absent object (by object id) |")
    print("|---|---|---|---|---|")
    for folder in argv[2:]:
        images, right, wrong, absent = count(folder, threshold)
        by_object = ", ".join(f"{o}: {n}" for o, n in sorted(absent.items())) or "-"
        print(f"| {os.path.basename(os.path.normpath(folder))} | {images} | {right} | {wrong} | "
              f"{sum(absent.values())} ({by_object}) |")


if __name__ == "__main__":
    main(sys.argv)
