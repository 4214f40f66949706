#!/usr/bin/env python3
"""Asset.query throughput, measured as `nerf-asset bench` measures its `query` stage: N
points uniform in the asset's box with one random direction each (spatial + vdep), the
median of --reps timed runs after one warm-up, on the CPU backend. Figures: BENCHMARKS.md.

    python query_throughput.py FILE [--points 1000000] [--reps 5] [--backend cpu]
"""

import argparse
import json
import statistics
import time

import numpy as np

import nerf_asset


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--backend", default="cpu")
    args = ap.parse_args()
    asset = nerf_asset.open(args.file)
    node = asset.info["nodes"][0]
    # The box is stored x, z, y (bbox_*_xzy); the asset frame is x, y, z.
    lo = np.array(node["bbox_min_xzy"]["value"], np.float32)[[0, 2, 1]]
    hi = np.array(node["bbox_max_xzy"]["value"], np.float32)[[0, 2, 1]]
    rng = np.random.default_rng(1)
    pts = (lo + (hi - lo) * rng.random((args.points, 3), dtype=np.float32)).astype(np.float32)
    dirs = rng.uniform(-1, 1, (args.points, 3)).astype(np.float32)
    asset.query(pts, dirs, backend=args.backend)  # warm-up (and prepare)
    runs = []
    for _ in range(args.reps):
        t = time.perf_counter()
        asset.query(pts, dirs, backend=args.backend)
        runs.append(time.perf_counter() - t)
    med = statistics.median(runs)
    print(json.dumps({"points": args.points, "median_ms": med * 1e3, "points_per_s": args.points / med,
                      "runs_ms": [r * 1e3 for r in runs]}))


if __name__ == "__main__":
    main()
