"""examples/python/ray_thumbnails.py on a local Ray over the committed valid fixtures plus
one invalid file: a thumbnail per valid asset, the invalid one a reported failure."""

import json
import shutil
import subprocess
import sys

import numpy as np

import nerf_asset
from conftest import FIXTURES, ROOT, VALID, quantize8, read_png

BAD = FIXTURES / "invalid" / "gamma_zero.gltf"


def test_ray_thumbnails(tmp_path):
    src = tmp_path / "assets"
    (src / "bad").mkdir(parents=True)
    for p in VALID:
        shutil.copy(p, src / p.name)
    shutil.copy(BAD, src / "bad" / BAD.name)
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "ray_thumbnails.py"), str(src),
         "-o", str(out), "--size", "24", "--num-cpus", "2", "--backend", "cpu"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 1, f"exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    report = json.loads((out / "report.json").read_text())
    assert report["assets"] == len(VALID) + 1 and report["failed"] == 1
    by_file = {e["file"]: e for e in report["results"]}
    bad = by_file[f"bad/{BAD.name}"]
    assert not bad["ok"]
    assert "nodes[0].extensions.ADOBE_nerf_asset.gamma" in bad["error"]
    assert bad["problems"][0]["code"] == "OUT_OF_RANGE"
    assert f"failed: bad/{BAD.name}" in r.stderr
    for p in VALID:
        e = by_file[p.name]
        assert e["ok"], e
        thumb = read_png(out / e["thumbnail"])
        # The task's thumbnail is the frame this process renders.
        expected = quantize8(nerf_asset.open(p).render(24, 24, backend="cpu")[..., :3])
        np.testing.assert_array_equal(thumb, expected)
