"""The GIL is released during a query: two Python threads querying at once finish sooner
than one thread doing both queries.

Each asset runs the CPU backend on a rayon pool of one thread of its own (open(...,
threads=1)), so the only parallelism is between the Python threads: with the GIL held the
two would take as long as one thread doing both (speedup 1.0)."""

import os
import threading
import time

import numpy as np

import nerf_asset
from conftest import FIXTURES

# A 2-core machine shared with other jobs gives less than the ideal 2x; a held GIL gives at
# most ~1.05 (timer noise). 1.3 separates the two with room on both sides.
MIN_SPEEDUP = 1.3


def test_two_threads_beat_one():
    path = FIXTURES / "valid" / "random-small.gltf"
    assets = [nerf_asset.open(path, threads=1) for _ in range(2)]
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 1, size=(60_000, 3)).astype(np.float32)
    dirs = rng.normal(size=(60_000, 3)).astype(np.float32)
    for a in assets:
        a.query(pts[:100], dirs[:100], backend="cpu")  # prepare outside the timing

    def work(a):
        a.query(pts, dirs, backend="cpu")

    def one_thread():
        t = time.perf_counter()
        work(assets[0])
        work(assets[1])
        return time.perf_counter() - t

    def two_threads():
        ts = [threading.Thread(target=work, args=(a,)) for a in assets]
        t = time.perf_counter()
        for th in ts:
            th.start()
        for th in ts:
            th.join()
        return time.perf_counter() - t

    if (os.cpu_count() or 1) < 2:
        raise AssertionError("this test needs at least 2 CPU cores")
    best = 0.0
    rounds = []
    for _ in range(3):  # the best of 3: a burst of load elsewhere only ever lowers it
        one, two = one_thread(), two_threads()
        rounds.append((one, two))
        best = max(best, one / two)
        if best >= 1.6:
            break
    print(f"one thread {rounds[-1][0]*1e3:.0f} ms, two threads {rounds[-1][1]*1e3:.0f} ms, best speedup {best:.2f}")
    assert best >= MIN_SPEEDUP, f"two threads were only {best:.2f}x faster than one: {rounds}"
