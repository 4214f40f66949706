"""The GIL is released during a query: another Python thread keeps running while it computes.

A counter thread notes the longest pause between two of its iterations while the main thread
runs one long query. With the GIL held for the call, that pause is the whole call; released,
it is a scheduler slice. This asserts what releasing the GIL means rather than a speedup,
which a loaded 2-core machine can erase (two threads of 240 ms each took 245 ms together while
other builds ran)."""

import threading
import time

import numpy as np

import nerf_asset
from conftest import FIXTURES


def test_python_runs_while_a_query_computes():
    path = FIXTURES / "valid" / "random-small.gltf"
    asset = nerf_asset.open(path, threads=1)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 1, size=(400_000, 3)).astype(np.float32)
    dirs = rng.normal(size=(400_000, 3)).astype(np.float32)
    asset.query(pts[:100], dirs[:100], backend="cpu")  # prepare outside the window

    stop = threading.Event()
    longest = [0.0]
    iterations = [0]

    def counter():
        last = time.perf_counter()
        while not stop.is_set():
            now = time.perf_counter()
            longest[0] = max(longest[0], now - last)
            last = now
            iterations[0] += 1

    th = threading.Thread(target=counter)
    th.start()
    time.sleep(0.05)  # the counter is running
    t = time.perf_counter()
    asset.query(pts, dirs, backend="cpu")
    call = time.perf_counter() - t
    time.sleep(0.05)  # a pause that ends after the call is measured too
    stop.set()
    th.join()
    print(f"query {call*1e3:.0f} ms, longest counter pause {longest[0]*1e3:.1f} ms, {iterations[0]} iterations")
    assert call >= 0.1, f"the query took only {call*1e3:.0f} ms: too short to tell"
    assert longest[0] < 0.5 * call, (
        f"the counter thread stopped for {longest[0]*1e3:.0f} ms of a {call*1e3:.0f} ms query: "
        "the GIL was held"
    )
