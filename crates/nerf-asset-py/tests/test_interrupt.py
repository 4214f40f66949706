"""Ctrl-C (SIGINT's KeyboardInterrupt, simulated with _thread.interrupt_main) stops render,
turntable, bake and query within a band of work and publishes nothing (calibrate polls the
same token, tested in nerf-asset-tools: no fixture calibrates for long); array inputs must
be real numbers."""

import _thread
import threading
import time

import numpy as np
import pytest

import nerf_asset
from conftest import FIXTURES

ASSET = FIXTURES / "valid" / "random-small.gltf"


def interrupted(work, after=0.3):
    """Runs work() with a simulated Ctrl-C `after` seconds in; returns the seconds from the
    interrupt to KeyboardInterrupt (the work is sized to run far longer uninterrupted)."""
    sent = []

    def ctrl_c():
        time.sleep(after)
        sent.append(time.monotonic())
        _thread.interrupt_main()

    t = threading.Thread(target=ctrl_c)
    t.start()
    with pytest.raises(KeyboardInterrupt):
        work()
    stopped = time.monotonic()
    t.join()
    assert sent, "the work finished before the interrupt: make it larger"
    return stopped - sent[0]


def test_render_stops_within_a_band():
    a = nerf_asset.open(ASSET)
    # 3000 x 3000 at 64 spp: minutes of work on any machine.
    assert interrupted(lambda: a.render(3000, 3000, spp=64, backend="cpu")) < 10


def test_turntable_stops_and_writes_nothing(tmp_path):
    a = nerf_asset.open(ASSET)
    out = tmp_path / "f_%03d.png"
    interrupted(lambda: a.turntable(out, 200, width=1500, height=1500, spp=16, backend="cpu"))
    assert list(tmp_path.iterdir()) == []


def test_bake_stops():
    a = nerf_asset.open(ASSET)
    assert interrupted(lambda: a.bake(density_shape=640, distance_shape=8, backend="cpu")) < 10


def test_query_stops_between_chunks():
    a = nerf_asset.open(ASSET)
    chunk = np.random.default_rng(0).uniform(-0.5, 0.5, (1 << 20, 3)).astype(np.float32)
    t = time.monotonic()
    a.query(chunk, backend="cpu")
    one = time.monotonic() - t
    pts = np.tile(chunk, (12, 1))
    # Twelve chunks; interrupted in the first, it stops after at most two.
    assert interrupted(lambda: a.query(pts, backend="cpu"), after=0.1 * one) < 3 * one + 1


@pytest.mark.parametrize("bad", [
    np.ones((4, 3), dtype=bool),
    np.array([["1", "2", "3"]]),
    np.array([[1, 2, None]], dtype=object),
    [[True, False, True]],
    np.ones((2, 3), dtype=np.complex64),
], ids=["bool", "str", "object", "bool-list", "complex"])
def test_non_real_arrays_raise_type_error(bad):
    a = nerf_asset.open(ASSET)
    with pytest.raises(TypeError, match="points: expected real numbers"):
        a.query(bad, backend="cpu")
    with pytest.raises(TypeError, match="dirs: expected real numbers"):
        a.query(np.zeros((len(np.asarray(bad)), 3)), bad, backend="cpu")
    with pytest.raises(TypeError, match="image: expected real numbers"):
        nerf_asset.save_png("never-written.png", bad)


def test_int_and_float_arrays_convert():
    a = nerf_asset.open(ASSET)
    ints = a.query(np.zeros((2, 3), dtype=np.int64), backend="cpu")
    floats = a.query(np.zeros((2, 3), dtype=np.float64), backend="cpu")
    np.testing.assert_array_equal(ints["sigma"], floats["sigma"])
