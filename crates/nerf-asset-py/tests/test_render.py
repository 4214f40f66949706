"""Asset.render gives the frame `nerf-asset render` writes (8-bit PNG) at the same camera,
and save_png writes the same file."""

import numpy as np
import pytest

import nerf_asset
from conftest import VALID, quantize8, read_png

CAMERAS = [
    dict(),
    dict(azim=30.0, elev=-10.0, dist=3.0, fov=40.0),
    dict(azim=200.0, elev=25.0, lookat=(0.1, 0.0, -0.1), spp=4, exposure=0.5),
]


def cli_flags(cam):
    flags = []
    for k, v in cam.items():
        if k == "lookat":
            v = ",".join(map(str, v))
        flags += [f"--{k}", str(v)]
    return flags


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.name)
@pytest.mark.parametrize("cam", range(len(CAMERAS)))
def test_render_matches_cli_png(path, cam, cli, tmp_path):
    cam = CAMERAS[cam]
    out = tmp_path / "cli.png"
    cli("render", path, "-o", out, "--width", 48, "--height", 40, "--backend", "cpu",
        "--unclamped", *cli_flags(cam))
    expected = read_png(out)
    img = nerf_asset.open(path).render(48, 40, backend="cpu", unclamped=True, **cam)
    assert img.shape == (40, 48, 4) and img.dtype == np.float32
    np.testing.assert_array_equal(quantize8(img[..., :3]), expected)
    # The bindings' PNG writer is the CLI's: the same bytes.
    nerf_asset.save_png(tmp_path / "py.png", img[..., :3])
    assert (tmp_path / "py.png").read_bytes() == out.read_bytes()


def test_render_depth_and_alpha(tmp_path):
    asset = nerf_asset.open(VALID[0])
    rgba, depth = asset.render(32, 32, depth=True, backend="cpu")
    assert rgba.shape == (32, 32, 4) and depth.shape == (32, 32)
    hit = rgba[..., 3] > 0.5
    assert hit.any() and (depth[hit] > 0).all()


def test_render_rejects_bad_arguments(tmp_path):
    asset = nerf_asset.open(VALID[0])
    with pytest.raises(ValueError, match="spp: 3 is not a perfect square"):
        asset.render(8, 8, spp=3)
    with pytest.raises(ValueError, match="fov"):
        asset.render(8, 8, fov=0.0)
    # The engine's frame checks (FrameRequest), as `render` and `serve` apply them.
    with pytest.raises(ValueError, match="size: 0 x 8 has no pixels"):
        asset.render(0, 8)
    with pytest.raises(ValueError, match="size: .*2\\^28"):
        asset.render(1 << 15, (1 << 13) + 1)
    with pytest.raises(ValueError, match="gamma: must be > 0"):
        asset.render(8, 8, gamma=0.0)
    with pytest.raises(ValueError, match="background"):
        asset.render(8, 8, background=(2.0, 0.0, 0.0))
    img = asset.render(8, 8, backend="cpu")
    nerf_asset.save_png(tmp_path / "a.png", img)
    (tmp_path / "a.png").write_bytes(b"precious")
    with pytest.raises(nerf_asset.FormatError, match="exists"):
        nerf_asset.save_png(tmp_path / "a.png", img)
    assert (tmp_path / "a.png").read_bytes() == b"precious"
