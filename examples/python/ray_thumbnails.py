#!/usr/bin/env python3
"""Validate every asset under a directory and render a thumbnail of each, one Ray task per
asset. A bad asset, or any exception of a task, is a reported failure, not a crashed job.

    python ray_thumbnails.py ASSETS_DIR -o OUT_DIR [--size 128] [--backend auto]
        [--address ADDR] [--num-cpus N] [--runtime-env JSON] [--force]

On a laptop it starts a local Ray (`ray.init()`, --num-cpus to cap it); on a cluster pass
--address (e.g. `auto` on a cluster node, or `ray://head:10001`), unchanged otherwise: every
node needs the nerf_asset wheel installed and the assets readable at the paths the driver
sees (tasks are given absolute paths). Tasks write nothing: each returns its PNG bytes and
its report entry to the driver, which alone writes OUT_DIR (on its own machine, wherever the
tasks ran): OUT_DIR/<name>.png per valid asset and OUT_DIR/report.json (last), each written
atomically (a unique temporary file in OUT_DIR, fsync, then rename; an existing file is kept
unless --force). Every report entry says ok, the thumbnail and the warnings, or the error:
its type, its message and, for a `NerfAssetError`, its problems. Exits 0 when every asset
passed, 1 otherwise, 2 when it could not run.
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


def where() -> dict:
    """Which worker ran a task (the report says so, which helps on a cluster)."""
    node = None
    if ray.is_initialized():
        try:
            node = ray.get_runtime_context().get_node_id()
        except Exception:  # noqa: BLE001 - only informative
            node = None
    return {"node": node, "pid": os.getpid(), "cwd": os.getcwd()}


def run_task(path: str, rel: str, size: int, backend: str):
    """One asset: validate, open, render to PNG bytes. Returns (entry, png bytes or None).
    Never raises: any exception becomes a failed entry with its type and message."""
    import nerf_asset

    start = time.perf_counter()
    entry = {"file": rel, "ok": False, "worker": where()}
    png = None
    try:
        problems = nerf_asset.validate(path)
        errors = [p for p in problems if p["severity"] == "error"]
        entry["warnings"] = [p for p in problems if p["severity"] == "warning"]
        if errors:
            first = errors[0]
            entry["error"] = f"{rel}: {first['path'] or 'file'}: {first['message']} [{first['code']}]"
            entry["error_type"] = "ValidationError"
            entry["problems"] = errors
            return entry, None
        # One thread per task: Ray gave this task one CPU (num_cpus=1 below).
        asset = nerf_asset.open(path, threads=1)
        image = asset.render(size, size, backend=backend)
        # Encoded by the bindings (the quantization `nerf-asset render` uses), in a
        # directory private to this task: nothing is left on the worker's node.
        with tempfile.TemporaryDirectory(prefix="nerf-asset-thumb-") as d:
            tmp = Path(d) / "thumb.png"
            nerf_asset.save_png(tmp, image[..., :3])
            png = tmp.read_bytes()
        entry.update(ok=True, thumbnail=thumbnail_name(Path(rel)), backend=asset.backend_kind(backend))
    except nerf_asset.NerfAssetError as e:
        entry.update(error=str(e), error_type=type(e).__name__, problems=list(getattr(e, "problems", [])))
    except Exception as e:  # noqa: BLE001 - every failure of a task is a report entry
        entry.update(error=f"{rel}: {type(e).__name__}: {e}", error_type=type(e).__name__)
    finally:
        entry["seconds"] = round(time.perf_counter() - start, 4)
    return entry, png


process = ray.remote(num_cpus=1)(run_task)


def failed_entry(rel: str, e: BaseException) -> dict:
    """The entry of a task that did not return (its worker died, Ray could not run it)."""
    return {"file": rel, "ok": False, "error": f"{rel}: {type(e).__name__}: {e}", "error_type": type(e).__name__}


def write_atomically(path: Path, data: bytes, force: bool) -> None:
    """Writes `data` to `path` through a unique temporary file in the same directory, synced,
    then renamed into place (`force`) or hard-linked (no-clobber: FileExistsError when `path`
    exists), and the directory synced: a reader never sees a partial file."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())
        if force:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)
            os.unlink(tmp)
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def find_assets(root: Path):
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in (".gltf", ".glb"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("assets", type=Path, help="directory searched recursively for .gltf / .glb")
    ap.add_argument("-o", "--output", type=Path, required=True, help="directory for thumbnails and report.json")
    ap.add_argument("--size", type=int, default=128, help="thumbnail width and height")
    ap.add_argument("--backend", default="auto", choices=["cpu", "wgpu", "auto"])
    ap.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (ignored with --address)")
    ap.add_argument("--runtime-env", default=None, help="Ray runtime_env for the tasks, as JSON (e.g. a working_dir)")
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

    try:
        runtime_env = json.loads(args.runtime_env) if args.runtime_env else None
    except json.JSONDecodeError as e:
        print(f"error: --runtime-env: {e}", file=sys.stderr)
        return 2

    start = time.perf_counter()
    if args.address:
        ray.init(address=args.address, runtime_env=runtime_env)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, runtime_env=runtime_env)
    results = []
    try:
        rels = [str(p.relative_to(args.assets)) for p in paths]
        futures = [process.remote(str(p.resolve()), rel, args.size, args.backend) for p, rel in zip(paths, rels)]
        for rel, f in zip(rels, futures):
            try:
                entry, png = ray.get(f)
            except Exception as e:  # noqa: BLE001 - a worker that died is a failed entry
                entry, png = failed_entry(rel, e), None
            if png is not None:
                out = args.output / entry["thumbnail"]
                try:
                    write_atomically(out, png, args.force)
                except FileExistsError:
                    entry.update(ok=False, error=f"{out}: exists (pass --force to replace it)", error_type="FileExistsError")
                except OSError as e:
                    entry.update(ok=False, error=f"{out}: {e.strerror or e}", error_type=type(e).__name__)
            results.append(entry)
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
    write_atomically(report_path, (json.dumps(report, indent=2) + "\n").encode(), args.force)
    for r in failed:
        print(f"failed: {r['error']}", file=sys.stderr)
    print(f"{report['ok']} of {len(results)} assets ok, {len(failed)} failed, in {took:.1f} s; report: {report_path}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
