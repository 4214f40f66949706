"""Asset.query returns the same arrays as `nerf-asset query` (.npz) on every valid fixture."""

import numpy as np
import pytest

import nerf_asset
from conftest import VALID


def random_inputs(seed: int, n: int):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1.2, 1.2, size=(n, 3)).astype(np.float32)
    dirs = rng.normal(size=(n, 3)).astype(np.float32)
    return pts, dirs


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.name)
def test_query_matches_cli(path, cli, tmp_path):
    pts, dirs = random_inputs(7, 1500)
    np.save(tmp_path / "p.npy", pts)
    np.save(tmp_path / "d.npy", dirs)
    cli("query", path, "--points", tmp_path / "p.npy", "--dirs", tmp_path / "d.npy",
        "-o", tmp_path / "q.npz", "--backend", "cpu")
    expected = dict(np.load(tmp_path / "q.npz"))
    got = nerf_asset.open(path).query(pts, dirs, backend="cpu")
    assert set(got) == set(expected) - {"point", "dir"}
    for name, arr in got.items():
        assert arr.dtype == np.float32, name
        assert arr.shape == expected[name].shape, name
        # Same backend, same kernels, same order of operations: identical bits.
        np.testing.assert_array_equal(arr, expected[name], err_msg=f"{path.name}: {name}")


def test_query_without_dirs_and_float64_input():
    asset = nerf_asset.open(VALID[0])
    pts, _ = random_inputs(1, 64)
    a = asset.query(pts, backend="cpu")
    assert set(a) == {"spatial", "sigma", "diffuse", "features"}
    b = asset.query(pts.astype(np.float64).tolist(), backend="cpu")
    np.testing.assert_array_equal(a["sigma"], b["sigma"])
    assert a["sigma"].shape == (64,)
    assert a["diffuse"].shape == (64, 3)


def test_query_rejects_bad_shapes():
    asset = nerf_asset.open(VALID[0])
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\)"):
        asset.query(np.zeros((4, 2), np.float32))
    with pytest.raises(ValueError, match="dirs: 3 directions for 4 points"):
        asset.query(np.zeros((4, 3), np.float32), np.ones((3, 3), np.float32))
    with pytest.raises(ValueError, match="backend"):
        asset.query(np.zeros((4, 3), np.float32), backend="tpu")
