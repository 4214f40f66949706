"""Ctrl-C during long work: render, turntable, bake, calibrate and query stop within a tile,
a chunk or a combination, raise KeyboardInterrupt and publish nothing.

Each case runs in its own interpreter (a SIGINT in the pytest process would be pytest's),
where a timer thread sends the process SIGINT shortly after the call starts, as a terminal's
Ctrl-C would. The work asked for takes minutes uninterrupted, so finishing instead of raising
fails the test, and so does raising late."""

import json
import subprocess
import sys
import textwrap

import pytest

from conftest import FIXTURES

ASSET = FIXTURES / "valid" / "random-small.gltf"

# Seconds after the call starts at which SIGINT arrives, and how long the work may then take
# to stop: a tile, a chunk or a combination, far under the minutes the work would take.
DELAY = 0.5
STOP_WITHIN = 5.0

# name: (setup before the timer starts, the call it interrupts)
CASES = {
    "render": ("", "asset.render(800, 800, spp=64, backend='cpu')"),
    "turntable": ("", "asset.turntable(out / 'spin.gif', 2000, width=400, height=400, spp=16, backend='cpu')"),
    "bake": ("", "asset.bake(density_shape=[512, 512, 512], distance_shape=[256, 256, 256], backend='cpu')"),
    # Calibration samples the density grid's nodes: a baked grid with millions of them.
    "calibrate": ("asset = asset.bake(density_shape=[160, 160, 160], distance_shape=[8, 8, 8], backend='cpu')",
                  "asset.calibrate(samples=4_000_000, backend='cpu')"),
    "query": ("points = np.random.default_rng(0).random((20_000_000, 3), dtype=np.float32) * 2 - 1",
              "asset.query(points, backend='cpu')"),
}


def run_interrupted(setup: str, call: str, out) -> dict:
    script = textwrap.dedent(f"""
        import json, os, signal, sys, threading, time
        from pathlib import Path
        import numpy as np
        import nerf_asset
        asset = nerf_asset.open({str(ASSET)!r})
        out = Path({str(out)!r})
        {setup}
        threading.Timer({DELAY}, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        start = time.monotonic()
        try:
            {call}
            outcome = "finished"
        except KeyboardInterrupt:
            outcome = "interrupted"
        print(json.dumps({{"outcome": outcome, "seconds": time.monotonic() - start}}))
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", sorted(CASES))
def test_ctrl_c_interrupts_long_work(name, tmp_path):
    got = run_interrupted(*CASES[name], tmp_path)
    assert got["outcome"] == "interrupted", f"{name}: {got}"
    assert got["seconds"] < DELAY + STOP_WITHIN, f"{name} stopped late: {got}"
    # Nothing published: no output, no temporary file left beside it.
    assert list(tmp_path.iterdir()) == [], f"{name} left {list(tmp_path.iterdir())}"
