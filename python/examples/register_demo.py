#!/usr/bin/env python3
"""Trains a quick forest of the generated demo object, registers it in the demo scene and
prints the pose, its error against the truth and where the time went.

    PYTHONPATH=build/python /usr/bin/python3 python/examples/register_demo.py [forest.ihf]

With a forest file (hocp_train writes them) it loads that instead of training. Your own
data: hocp.read_depth_png(path) gives H x W metres, K is (fx, fy, cx, cy), box (x, y, w, h).
"""
import sys

import numpy as np

import hocp

scene = hocp.demo_scene(seed=2)  # depth (H x W, metres), K, box, the true pose
if len(sys.argv) > 1:
    forest = hocp.Forest.load(sys.argv[1])
else:
    print("training a quick forest of the demo object (a few seconds)...")
    forest = hocp.train(preset="quick", distance=0.8)
print(f"forest of '{forest.name}', {forest.diameter * 1e3:.0f} mm across")

r = forest.register(scene["depth"], scene["K"], scene["box"])
if not r["ok"]:
    sys.exit(f"no pose: {r['error']}")
np.set_printoptions(precision=4, suppress=True)
print("pose (model to camera, metres):")
print(r["pose"])
print(f"score {r['score']:.3f}, output iteration {r['output_iteration']} of {len(r['iterations'])}, "
      f"{r['seconds'] * 1e3:.0f} ms")
for k, it in enumerate(r["iterations"]):
    print(f"  k={k}: score {it['score']:.3f}, {it['pixels']} pixels, features {it['seconds_features'] * 1e3:.1f} ms, "
          f"forest {it['seconds_forest'] * 1e3:.1f} ms, modes {it['seconds_modes'] * 1e3:.1f} ms")
centre = np.append(forest.points.mean(axis=0), 1.0)
error = np.linalg.norm((r["pose"] @ centre - scene["pose"] @ centre)[:3])
print(f"the object's centre is {error * 1e3:.1f} mm from the truth ({error / forest.diameter:.3f} diameters)")
