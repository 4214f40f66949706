#!/usr/bin/env python3
"""Validate every asset under a directory and render a thumbnail of each, one Ray task per
asset. A bad asset is a reported failure, not a crashed job.

    python ray_thumbnails.py ASSETS_DIR -o OUT_DIR [--size 128] [--backend auto]
        [--address ADDR] [--num-cpus N] [--force]

On a laptop it starts a local Ray (`ray.init()`, --num-cpus to cap it); on a cluster pass
--address (e.g. `auto` on a cluster node, or `ray://head:10001`), unchanged otherwise: every
node needs the nerf_asset wheel installed. Writes OUT_DIR/<name>.png per valid asset and
OUT_DIR/report.json (atomically, at the end) with one entry per asset: ok, the thumbnail, the
warnings, or the error and its problems. Exits 0 when every asset passed, 1 otherwise.
"""

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import ray


def thumbnail_name(rel: Path) -> str:
    # Flat names: sub/dir/a.gltf -> sub__dir__a.gltf.png (the extension kept: a.gltf and a.glb differ).
    return "__".join(rel.parts) + ".png"


@ray.remote(num_cpus=1)
def process(path: str, rel: str, out_dir: str, size: int, backend: str, force: bool) -> dict:
    """One asset: validate, open, render, save. Runs on a Ray worker."""
    import nerf_asset

    start = time.perf_counter()
    entry = {"file": rel, "ok": False}
    try:
        problems = nerf_asset.validate(path)
        errors = [p for p in problems if p["severity"] == "error"]
        entry["warnings"] = [p for p in problems if p["severity"] == "warning"]
        if errors:
            first = errors[0]
            entry["error"] = f"{rel}: {first['path'] or 'file'}: {first['message']} [{first['code']}]"
            entry["problems"] = errors
            return entry
        # One thread per task: Ray gave this task one CPU (num_cpus=1 above).
        asset = nerf_asset.open(path, threads=1)
        image = asset.render(size, size, backend=backend)
        out = Path(out_dir) / thumbnail_name(Path(rel))
        nerf_asset.save_png(out, image[..., :3], overwrite=force)
        entry.update(ok=True, thumbnail=out.name, backend=asset.backend_kind(backend))
    except nerf_asset.NerfAssetError as e:
        entry["error"] = str(e)
        entry["problems"] = list(getattr(e, "problems", []))
    finally:
        entry["seconds"] = round(time.perf_counter() - start, 4)
    return entry


def find_assets(root: Path):
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in (".gltf", ".glb"))


def write_atomically(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("assets", type=Path, help="directory searched recursively for .gltf / .glb")
    ap.add_argument("-o", "--output", type=Path, required=True, help="directory for thumbnails and report.json")
    ap.add_argument("--size", type=int, default=128, help="thumbnail width and height")
    ap.add_argument("--backend", default="auto", choices=["cpu", "wgpu", "auto"])
    ap.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (ignored with --address)")
    ap.add_argument("--force", action="store_true", help="replace existing thumbnails and report")
    args = ap.parse_args(argv)

    if not args.assets.is_dir():
        print(f"error: {args.assets}: not a directory", file=sys.stderr)
        return 2
    args.output.mkdir(parents=True, exist_ok=True)
    report_path = args.output / "report.json"
    if report_path.exists() and not args.force:
        print(f"error: {report_path}: exists (pass --force to replace it)", file=sys.stderr)
        return 2
    paths = find_assets(args.assets)

    start = time.perf_counter()
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False)
    try:
        futures = [
            process.remote(str(p), str(p.relative_to(args.assets)), str(args.output.resolve()),
                           args.size, args.backend, args.force)
            for p in paths
        ]
        results = ray.get(futures)
    finally:
        ray.shutdown()
    took = time.perf_counter() - start

    failed = [r for r in results if not r["ok"]]
    report = {
        "assets": len(results),
        "ok": len(results) - len(failed),
        "failed": len(failed),
        "seconds": round(took, 3),
        "results": results,
    }
    write_atomically(report_path, json.dumps(report, indent=2) + "\n")
    for r in failed:
        print(f"failed: {r['error']}", file=sys.stderr)
    print(f"{report['ok']} of {len(results)} assets ok, {len(failed)} failed, in {took:.1f} s; report: {report_path}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
