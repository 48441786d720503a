"""The hocp Python module against the C++ tools and against known answers.

Run by ctest (python_tests) with PYTHONPATH at the built module and HOCP_REGISTER_EXE at
the built hocp_register.
"""
import json
import os
import subprocess

import numpy as np
import pytest

import hocp


@pytest.fixture(scope="module")
def scene():
    return hocp.demo_scene(2)


@pytest.fixture(scope="module")
def forest(tmp_path_factory):
    """A quick forest of the demo object, saved so that hocp_register reads the same one."""
    f = hocp.train(preset="quick", distance=0.8, seed=1, threads=2)
    path = tmp_path_factory.mktemp("forest") / "demo.ihf"
    f.save(str(path))
    return f, str(path)


def centre_error(forest, pose, truth):
    c = np.append(forest.points.mean(axis=0), 1.0)
    return np.linalg.norm((pose @ c)[:3] - (truth @ c)[:3])


def test_registers_the_demo_object_near_the_truth(scene, forest):
    forest, _ = forest
    r = forest.register(scene["depth"], scene["K"], scene["box"])
    assert r["ok"], r["error"]
    assert r["pose"].shape == (4, 4)
    np.testing.assert_allclose(r["pose"][:3, :3] @ r["pose"][:3, :3].T, np.eye(3), atol=1e-6)  # float inside
    assert centre_error(forest, r["pose"], scene["pose"]) < 0.1 * forest.diameter
    # The output is the iteration it names, the best-scoring one.
    k = r["output_iteration"]
    assert np.array_equal(r["pose"], r["iterations"][k]["pose"])
    assert r["score"] == max(it["score"] for it in r["iterations"])
    assert len(r["iterations"]) == 6 and r["hypotheses"]


def test_the_same_pose_as_hocp_register_to_the_last_bit(scene, forest, tmp_path):
    forest, forest_path = forest
    depth_png = tmp_path / "depth.png"
    hocp.write_depth_png(str(depth_png), scene["depth"])
    depth = hocp.read_depth_png(str(depth_png))  # millimetre steps, as the tool reads it
    height, width = depth.shape
    fx, fy, cx, cy = scene["K"]
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"fx": fx, "fy": fy, "cx": cx, "cy": cy, "width": width, "height": height}))
    out = tmp_path / "r.json"
    box = ",".join(str(v) for v in scene["box"])
    subprocess.run([os.environ["HOCP_REGISTER_EXE"], "--forest", forest_path, "--depth", str(depth_png),
                    "--camera", str(camera), "--box", box, "--json", str(out)], check=True, capture_output=True)
    cpp = json.loads(out.read_text())
    py = forest.register(depth, scene["K"], scene["box"])
    assert np.array_equal(np.array(cpp["pose"]), py["pose"])
    assert cpp["score"] == py["score"]
    assert cpp["output_iteration"] == py["output_iteration"]
    assert len(cpp["hypotheses"]) == len(py["hypotheses"])


def test_a_saved_forest_loads_back_to_the_same_registration(scene, forest):
    forest, forest_path = forest
    loaded = hocp.Forest.load(forest_path)
    assert loaded.name == forest.name and loaded.diameter == forest.diameter
    a = forest.register(scene["depth"], scene["K"], scene["box"], "iterations=1")
    b = loaded.register(scene["depth"], scene["K"], scene["box"], "iterations=1")
    assert np.array_equal(a["pose"], b["pose"])
    assert len(a["iterations"]) == 2


def test_descriptors_do_not_move_with_the_cloud():
    # A sphere of 5 cm radius at 0.8 m, then shifted 5 cm sideways: the cube normalisation
    # removes the shift, so every histogram is the same.
    rng = np.random.default_rng(1)
    v = rng.normal(size=(3000, 3))
    points = (0.05 * v / np.linalg.norm(v, axis=1)[:, None] + [0.0, 0.0, 0.8]).astype(np.float32)
    a = hocp.descriptors(points, centres=[0, 500, 1000], N=48, d=128)
    b = hocp.descriptors(points + np.float32([0.05, 0.0, 0.0]), centres=[0, 500, 1000], N=48, d=128)
    assert a["histograms"].shape == (3, 128) and a["histograms"].dtype == np.float32
    assert a["valid"].all() and list(a["centres"]) == [0, 500, 1000]
    assert (a["histograms"].sum(axis=1) > 0).all()
    np.testing.assert_allclose(a["histograms"], b["histograms"], atol=1e-5)
    with pytest.raises(ValueError, match="N x 3"):
        hocp.descriptors(points[:, :2])


def test_the_benchmark_methods_on_one_target(scene, forest):
    forest, _ = forest
    icp = hocp.run_method("icp", scene["depth"], scene["K"], scene["box"])
    assert icp["ok"], icp["error"]
    assert icp["pose"].shape == (4, 4) and icp["seconds"] > 0
    # The ihf method is the estimator with its default options on the same crop.
    ihf = hocp.run_method("ihf", scene["depth"], scene["K"], scene["box"], forest=forest)
    assert ihf["ok"], ihf["error"]
    direct = forest.register(scene["depth"], scene["K"], scene["box"])
    np.testing.assert_allclose(ihf["pose"], direct["pose"], atol=1e-12)
    assert "forest votes" in ihf["stages"]
    assert "ihf" in hocp.method_names() and "pcl-ppf+icp" in hocp.method_names()
    # Told that the box is made as the benchmark's, the refined pool's score also weighs how
    # the pose fills it: a factor of at most 1 on the same pose, and the pose is still right.
    told = hocp.run_method("ihf+refine", scene["depth"], scene["K"], scene["box"], forest=forest, box_margin=0.1)
    blind = hocp.run_method("ihf+refine", scene["depth"], scene["K"], scene["box"], forest=forest)
    assert told["ok"] and blind["ok"], (told["error"], blind["error"])
    assert np.linalg.norm(told["pose"][:3, 3] - scene["pose"][:3, 3]) < 0.01
    if np.allclose(told["pose"], blind["pose"], atol=1e-12):
        assert 0.8 * blind["score"] < told["score"] <= blind["score"]


def test_bad_input_is_an_exception_that_names_it(scene, forest):
    forest, _ = forest
    with pytest.raises(ValueError, match="box is"):
        forest.register(scene["depth"], scene["K"], (1, 2, 3))
    with pytest.raises(ValueError, match="K is"):
        forest.register(scene["depth"], (500, 500), scene["box"])
    with pytest.raises(ValueError, match="H x W"):
        forest.register(np.zeros((4, 4, 4), np.float32), scene["K"], scene["box"])
    with pytest.raises(RuntimeError, match="no_such.ihf"):
        hocp.Forest.load("/no_such.ihf")
    with pytest.raises(RuntimeError, match="nonsense"):
        forest.register(scene["depth"], scene["K"], scene["box"], "nonsense=1")
    with pytest.raises(RuntimeError, match="iterate_below"):  # register() does not refine the pool
        forest.register(scene["depth"], scene["K"], scene["box"], "iterate_below=0.6")
    with pytest.raises(ValueError, match="box_margin"):
        hocp.run_method("ihf+refine", scene["depth"], scene["K"], scene["box"], forest=forest, box_margin=-0.5)
    with pytest.raises(ValueError, match="preset"):
        hocp.train(preset="fast")
    # Depth of nothing: no pose and a reason, not an exception.
    r = forest.register(np.zeros_like(scene["depth"]), scene["K"], scene["box"])
    assert not r["ok"] and "no valid depth" in r["error"]


def test_the_detector_finds_the_demo_object_without_a_box(scene, forest):
    forest, _ = forest
    det = hocp.Detector([forest], ids=[7], min_confidence=0.0)
    r = det.detect(scene["depth"], scene["K"])
    assert r["instances"], r
    best = r["instances"][0]
    assert best["obj_id"] == 7 and best["pose"].shape == (4, 4)
    confidences = [i["confidence"] for i in r["instances"]]
    assert confidences == sorted(confidences, reverse=True)
    # The object is among the instances (the score does not always rank it above a pose
    # fitted to a distractor: doc/detection.md).
    assert min(centre_error(forest, i["pose"], scene["pose"]) for i in r["instances"]) < 0.1 * forest.diameter
    with pytest.raises(ValueError, match="1 forests but 2 ids"):
        hocp.Detector([forest], ids=[1, 2])
