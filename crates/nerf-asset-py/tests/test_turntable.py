"""Asset.turntable writes the files `nerf-asset render --turntable` writes, and keeps what
was there unless overwrite=True."""

import pytest

import nerf_asset
from conftest import VALID


def test_frames_match_cli(cli, tmp_path):
    path = VALID[0]
    (tmp_path / "cli").mkdir()
    (tmp_path / "py").mkdir()
    cli("render", path, "-o", tmp_path / "cli" / "f_%02d.png", "--turntable", 3,
        "--width", 24, "--height", 20, "--backend", "cpu")
    asset = nerf_asset.open(path)
    asset.turntable(tmp_path / "py" / "f_%02d.png", 3, width=24, height=20, backend="cpu")
    for i in range(3):
        name = f"f_{i:02d}.png"
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    assert sorted(p.name for p in (tmp_path / "py").iterdir()) == [
        "f_00.png", "f_01.png", "f_02.png"]


def test_gif_and_no_clobber(tmp_path):
    asset = nerf_asset.open(VALID[0])
    out = tmp_path / "spin.gif"
    asset.turntable(out, 2, width=16, height=16, backend="cpu")
    assert out.read_bytes()[:6] == b"GIF89a"
    out.write_bytes(b"mine")
    with pytest.raises(nerf_asset.NerfAssetError, match="exists"):
        asset.turntable(out, 2, width=16, height=16, backend="cpu")
    assert out.read_bytes() == b"mine"
    asset.turntable(out, 2, width=16, height=16, backend="cpu", overwrite=True)
    assert out.read_bytes()[:6] == b"GIF89a"
    assert [p.name for p in tmp_path.iterdir()] == ["spin.gif"]


def test_bad_names_and_counts(tmp_path):
    asset = nerf_asset.open(VALID[0])
    with pytest.raises(nerf_asset.NerfAssetError, match="frames_%04d.png"):
        asset.turntable(tmp_path / "one.png", 2, backend="cpu")
    with pytest.raises(nerf_asset.NerfAssetError, match="frames: must be at least 1"):
        asset.turntable(tmp_path / "a.gif", 0, backend="cpu")
    assert list(tmp_path.iterdir()) == []
