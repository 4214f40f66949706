"""The rest of the API against the CLI: info == `inspect --json`, validate == `validate
--json`, mesh, bake + save, calibrate, conventions, adapters."""

import json

import numpy as np
import pytest

import nerf_asset
from conftest import FIXTURES, VALID


def without_timings(v):
    v = dict(v)
    v.pop("load_ms")
    return v


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.name)
def test_info_is_inspect_json(path, cli):
    expected = json.loads(cli("inspect", path, "--json").stdout)
    got = nerf_asset.open(path).info
    assert set(got["load_ms"]) == set(expected["load_ms"])
    assert without_timings(got) == without_timings(expected)


@pytest.mark.parametrize("name", ["all-optional.gltf", "gamma_zero.gltf"])
def test_validate_is_validate_json(name, cli):
    path = FIXTURES / "valid" / name
    if not path.exists():
        path = FIXTURES / "invalid" / name
    import subprocess
    from conftest import cli_path

    r = subprocess.run([str(cli_path()), "validate", str(path), "--json"], capture_output=True, text=True)
    expected = json.loads(r.stdout)["issues"]["messages"]
    got = nerf_asset.validate(path)
    assert [(p["code"], p["severity"], p["pointer"], p["path"], p["message"]) for p in got] == [
        (p["code"], p["severity"], p["pointer"], p["path"], p["message"]) for p in expected
    ]


def test_mesh_matches_stored_counts():
    path = FIXTURES / "valid" / "all-optional.gltf"
    asset = nerf_asset.open(path)
    verts, faces = asset.mesh()
    m = asset.info["nodes"][0]["mesh"]
    assert verts.shape == (m["vertices"], 3) and verts.dtype == np.float32
    assert faces.shape == (m["faces"], 3) and faces.dtype == np.uint32
    assert faces.max() < len(verts)
    with pytest.raises(nerf_asset.NerfAssetError, match="no mesh"):
        nerf_asset.open(FIXTURES / "valid" / "no-optional.gltf").mesh()


def test_bake_and_save_round_trip(tmp_path, cli):
    path = FIXTURES / "valid" / "sphere.gltf"
    baked = nerf_asset.open(path).bake(density_shape=16, distance_shape=(8, 8, 8), backend="cpu")
    node = baked.info["nodes"][0]
    assert node["density"]["shape"] == [16, 16, 16]
    assert node["distance_grid"]["shape"] == [8, 8, 8]
    out = tmp_path / "baked.glb"
    baked.save(out)
    out.write_bytes(b"precious")
    with pytest.raises(nerf_asset.FormatError, match="exists"):
        baked.save(out)
    assert out.read_bytes() == b"precious"
    baked.save(out, overwrite=True)
    # The CLI bakes the same grids.
    cli("bake", path, "-o", tmp_path / "cli.glb", "--density-shape", "16", "--distance-shape", "8", "--backend", "cpu")
    a = nerf_asset.open(out).info["nodes"][0]
    b = nerf_asset.open(tmp_path / "cli.glb").info["nodes"][0]
    assert a["density"] == b["density"] and a["distance_grid"] == b["distance_grid"]


def test_calibrate_and_conventions(cli):
    path = FIXTURES / "valid" / "two-spheres.gltf"
    cal = nerf_asset.open(path).calibrate(samples=200, backend="cpu")
    expected = json.loads(cli("calibrate", path, "--json", "--sampled-nodes", "200", "--backend", "cpu").stdout)
    assert cal["winner"] == expected["winner"]
    assert [r["label"] for r in cal["rows"]] == [r["label"] for r in expected["rows"]]
    asset = nerf_asset.open(path, conventions=cal["winner"])
    assert asset.conventions == cal["winner"]


def test_adapters_and_backend_kind():
    for a in nerf_asset.adapters():
        assert set(a) == {"name", "backend", "driver", "driver_info", "device_type"}
    asset = nerf_asset.open(VALID[0])
    assert asset.backend_kind("cpu") == "cpu"
    assert asset.backend_kind("auto") in ("cpu", "wgpu")
