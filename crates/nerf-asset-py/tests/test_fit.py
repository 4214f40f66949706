"""nerf_asset.fit_mesh / fit_images: tiny fits (small preset, a few steps) that return a
valid in-memory Asset with its report, call the progress callable per step and bake stage,
stop when it raises, run beside other Python threads, and refuse bad arguments by name."""

import json
import math
import threading
import time

import numpy as np
import pytest

import nerf_asset
from conftest import FIXTURES

# A unit cube with a red face colour (OBJ + MTL, no texture).
CUBE_OBJ = """mtllib cube.mtl
v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 0.5 -0.5
v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 0.5
usemtl red
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
"""
CUBE_MTL = "newmtl red\nKd 0.8 0.1 0.1\n"

TINY = dict(steps=3, batch=1024, eval_views=1, eval_size=16, threads=1)


@pytest.fixture
def cube(tmp_path):
    (tmp_path / "cube.mtl").write_text(CUBE_MTL)
    path = tmp_path / "cube.obj"
    path.write_text(CUBE_OBJ)
    return path


def test_fit_mesh_returns_a_valid_asset_with_its_report(cube, tmp_path):
    seen = []
    a = nerf_asset.fit_mesh(cube, seed=1, progress=seen.append, **TINY)
    assert isinstance(a, nerf_asset.Asset)
    steps = [p for p in seen if p["stage"] == "train"]
    assert [p["step"] for p in steps] == [1, 2, 3], steps
    assert all(p["total_steps"] == 3 and 0 <= p["fraction"] <= 1 for p in steps)
    assert all(math.isfinite(p["loss"]) and "sample_psnr" in p for p in steps)
    assert any(p["stage"] == "bake" for p in seen), seen
    r = a.fit_report
    assert r["fit"]["steps"] == 3 and r["seed"] == 1 and r["preset"] == "small"
    assert r["appearance"] == "unlit" and r["batch"] == 1024 and r["fit"]["threads"] == 1
    assert r["eval"]["views"] == 1 and math.isfinite(r["eval"]["psnr"]), r["eval"]
    json.dumps(r)  # plain JSON, as --report writes it
    out = tmp_path / "cube.gltf"
    a.save(out)
    assert not [p for p in nerf_asset.validate(out) if p["severity"] == "error"]
    assert nerf_asset.open(out).fit_report is None
    img = a.render(8, 8, backend="cpu")
    assert img.shape == (8, 8, 4) and np.isfinite(img).all()


def test_a_raising_progress_cancels_the_fit(cube):
    calls = []

    def stop(p):
        calls.append(p)
        if p["stage"] == "train" and p["step"] == 2:
            raise KeyError("enough")

    start = time.monotonic()
    with pytest.raises(KeyError, match="enough"):
        nerf_asset.fit_mesh(cube, progress=stop, **{**TINY, "steps": 1_000_000})
    # Cancelled at step 2 of a million: nothing after the raise reached the callable.
    assert time.monotonic() - start < 60
    assert calls[-1]["step"] == 2 and all(p["stage"] == "train" for p in calls)


def test_fits_run_beside_other_python_threads(cube):
    done = threading.Event()
    result = {}

    def work():
        result["asset"] = nerf_asset.fit_mesh(cube, **{**TINY, "steps": 20, "eval_views": 0})
        done.set()

    t = threading.Thread(target=work)
    t.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    # The GIL is released while training: this thread kept running during the fit.
    assert ticks > 10 and result["asset"].fit_report["fit"]["steps"] == 20


def test_bad_fit_arguments_are_named(cube, tmp_path):
    with pytest.raises(ValueError, match="preset"):
        nerf_asset.fit_mesh(cube, preset="huge")
    with pytest.raises(ValueError, match="appearance"):
        nerf_asset.fit_mesh(cube, appearance="shiny")
    with pytest.raises(ValueError, match="not both"):
        nerf_asset.fit_mesh(cube, steps=3, seconds=1.0)
    with pytest.raises(ValueError, match="seconds"):
        nerf_asset.fit_mesh(cube, seconds=-1.0)
    with pytest.raises(ValueError, match="background"):
        nerf_asset.fit_images(tmp_path / "t.json", background="green")
    missing = tmp_path / "missing.obj"
    with pytest.raises(nerf_asset.FormatError, match="missing.obj") as e:
        nerf_asset.fit_mesh(missing, **TINY)
    assert e.value.file == str(missing)
    with pytest.raises(nerf_asset.FormatError, match="t.json"):
        nerf_asset.fit_images(tmp_path / "t.json", steps=1)


def look_at(eye):
    """Camera-to-world pose (NeRF convention: the camera looks along -Z, y up) at the origin."""
    eye = np.asarray(eye, float)
    back = eye / np.linalg.norm(eye)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, back, eye
    return m


def write_dataset(tmp_path, asset, name, azims, size=24, fov=50.0):
    frames = []
    (tmp_path / name).mkdir()
    for i, az in enumerate(azims):
        t = math.radians(az)
        pose = look_at([3 * math.cos(t), 3 * math.sin(t), 1.2])
        img = asset.render(size, size, fov=fov, pose=pose.tolist(), backend="cpu")
        nerf_asset.save_png(tmp_path / name / f"r_{i}.png", img)
        frames.append({"file_path": f"./{name}/r_{i}", "transform_matrix": pose.tolist()})
    path = tmp_path / f"transforms_{name}.json"
    path.write_text(json.dumps({"camera_angle_x": math.radians(fov), "frames": frames}))
    return path


def test_fit_images_trains_on_a_rendered_dataset_and_scores_the_test_views(tmp_path):
    sphere = nerf_asset.open(FIXTURES / "valid" / "sphere.gltf")
    train = write_dataset(tmp_path, sphere, "train", [0, 90, 180, 270])
    test = write_dataset(tmp_path, sphere, "test", [45])
    seen = []
    a = nerf_asset.fit_images(train, test=test, steps=3, threads=1, background="white",
                              progress=seen.append)
    assert [p["step"] for p in seen if p["stage"] == "train"] == [1, 2, 3]
    assert all("test_psnr" in p for p in seen if p["stage"] == "train")
    r = a.fit_report
    assert r["fit"]["steps"] == 3 and r["background"] == "white" and r["val"] is None
    assert r["test"]["views"] == 1 and r["test"]["psnr"] > 0, r["test"]
    out = tmp_path / "fit.glb"
    a.save(out)
    assert not [p for p in nerf_asset.validate(out) if p["severity"] == "error"]
