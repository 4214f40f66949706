"""Shared fixtures of the nerf_asset pytest suite: the repository paths, the CLI the
bindings are compared against, and a small independent PNG reader."""

import os
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
FIXTURES = ROOT / "fixtures"
VALID = sorted(p for p in (FIXTURES / "valid").iterdir() if p.suffix in (".gltf", ".glb"))


def cli_path() -> Path:
    """The `nerf-asset` binary: $NERF_ASSET_CLI (set by `cargo xtask test`), else target/debug."""
    p = Path(os.environ.get("NERF_ASSET_CLI", ROOT / "target" / "debug" / "nerf-asset"))
    if not p.exists():
        raise RuntimeError(f"{p}: the nerf-asset CLI is missing; build it (cargo build -p nerf-asset-cli) or set NERF_ASSET_CLI")
    return p


@pytest.fixture(scope="session")
def cli():
    exe = cli_path()

    def run(*args):
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        assert r.returncode == 0, f"nerf-asset {' '.join(map(str, args))}: exit {r.returncode}\n{r.stderr}"
        return r

    return run


def read_png(path: Path) -> np.ndarray:
    """Decodes an 8-bit, non-interlaced PNG (gray, gray+alpha, RGB or RGBA) to (H, W, C)
    uint8, written here with zlib only so the comparison does not trust the encoder's own reader."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat, hdr = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
    w, h, depth, color, _, _, interlace = hdr
    assert depth == 8 and interlace == 0, f"{path}: only 8-bit non-interlaced PNGs are read here"
    c = {0: 1, 4: 2, 2: 3, 6: 4}[color]
    raw = zlib.decompress(idat)
    stride = w * c
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, dtype=np.int32)
        for x in range(stride):
            a = cur[x - c] if x >= c else 0
            b = prev[x]
            cc = prev[x - c] if x >= c else 0
            if f == 0:
                p = 0
            elif f == 1:
                p = a
            elif f == 2:
                p = b
            elif f == 3:
                p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - cc), abs(a - cc), abs(a + b - 2 * cc)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else cc)
            cur[x] = (line[x] + p) & 0xFF
        out[y] = cur
        prev = cur
    return out.reshape(h, w, c)


def quantize8(v: np.ndarray) -> np.ndarray:
    """SEMANTICS.md section 11: round(255 v) of the value clamped to [0, 1], NaN as 0, with
    halves rounded away from zero as Rust's f32::round does (numpy's round goes to even)."""
    v = np.nan_to_num(v.astype(np.float32), nan=0.0)
    scaled = np.clip(v, 0.0, 1.0) * np.float32(255.0)  # the f32 product, as in Rust
    return np.floor(scaled.astype(np.float64) + 0.5).astype(np.uint8)
