"""examples/python/ray_thumbnails.py on a local Ray with two workers whose working directory
(a runtime_env working_dir) is not the driver's, over the committed valid fixtures plus one
invalid file: every thumbnail lands in the OUT the driver named (relative to the driver's
directory), the invalid one is a reported failure; and any exception of a task becomes a
failed entry with its type and message."""

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import nerf_asset
from conftest import FIXTURES, ROOT, VALID, quantize8, read_png

BAD = FIXTURES / "invalid" / "gamma_zero.gltf"
EXAMPLE = ROOT / "examples" / "python" / "ray_thumbnails.py"


def test_ray_thumbnails_land_where_the_driver_asked(tmp_path):
    driver = tmp_path / "driver"
    src = driver / "assets"
    (src / "bad").mkdir(parents=True)
    for p in VALID:
        shutil.copy(p, src / p.name)
    shutil.copy(BAD, src / "bad" / BAD.name)
    workers = tmp_path / "workers"
    workers.mkdir()
    (workers / "marker.txt").write_text("the tasks' working directory\n")
    env = json.dumps({"working_dir": str(workers)})
    r = subprocess.run(
        [sys.executable, str(EXAMPLE), "assets", "-o", "out", "--size", "24", "--num-cpus", "2",
         "--backend", "cpu", "--runtime-env", env],
        cwd=driver, capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 1, f"exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    out = driver / "out"
    report = json.loads((out / "report.json").read_text())
    assert report["assets"] == len(VALID) + 1 and report["failed"] == 1
    by_file = {e["file"]: e for e in report["results"]}
    bad = by_file[f"bad/{BAD.name}"]
    assert not bad["ok"]
    assert "nodes[0].extensions.ADOBE_nerf_asset.gamma" in bad["error"]
    assert bad["problems"][0]["code"] == "OUT_OF_RANGE"
    assert f"failed: bad/{BAD.name}" in r.stderr
    cwds = {e["worker"]["cwd"] for e in report["results"]}
    assert str(driver) not in cwds, f"a task ran in the driver's directory: {cwds}"
    for c in cwds:
        # The tasks ran elsewhere (Ray's copy of the working_dir) and wrote nothing there: the
        # old example wrote OUT relative to wherever the task ran.
        assert not Path(c).is_relative_to(driver), c
        assert not Path(c, "out").exists(), c
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["report.json"] + [f"{p.name}.png" for p in VALID])
    for p in VALID:
        e = by_file[p.name]
        assert e["ok"], e
        thumb = read_png(out / e["thumbnail"])
        # The task's thumbnail is the frame this process renders.
        expected = quantize8(nerf_asset.open(p).render(24, 24, backend="cpu")[..., :3])
        np.testing.assert_array_equal(thumb, expected)
    # A second run keeps what is there unless --force.
    again = subprocess.run(
        [sys.executable, str(EXAMPLE), "assets", "-o", "out", "--num-cpus", "1"],
        cwd=driver, capture_output=True, text=True, timeout=60,
    )
    assert again.returncode == 2 and "--force" in again.stderr, again.stderr


def load_example():
    spec = importlib.util.spec_from_file_location("ray_thumbnails", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_any_task_exception_is_a_failed_entry(monkeypatch, tmp_path):
    mod = load_example()

    def boom(*_a, **_k):
        raise RuntimeError("out of disk on the worker")

    monkeypatch.setattr(nerf_asset, "open", boom)
    entry, png = mod.run_task(str(VALID[0]), VALID[0].name, 8, "cpu")
    assert png is None and not entry["ok"]
    assert entry["error_type"] == "RuntimeError"
    assert "out of disk on the worker" in entry["error"] and VALID[0].name in entry["error"]
    # A task that never returned (its worker died) is an entry too.
    died = mod.failed_entry("a.gltf", OSError("worker died"))
    assert died == {"file": "a.gltf", "ok": False, "error": "a.gltf: OSError: worker died",
                    "error_type": "OSError"}
    # The driver's writes: atomic, no-clobber unless forced.
    target = tmp_path / "t.png"
    mod.write_atomically(target, b"one", force=False)
    try:
        mod.write_atomically(target, b"two", force=False)
        raise AssertionError("an existing file was replaced without force")
    except FileExistsError:
        pass
    mod.write_atomically(target, b"three", force=True)
    assert target.read_bytes() == b"three"
    assert [p.name for p in tmp_path.iterdir()] == ["t.png"], "a temporary file was left behind"
