#!/usr/bin/env bash
# wgpu frame time and per-stage throughput on a real GPU (issue 5: 1920 x 1080 frame of the
# full-size analytic sphere, target >= 60 frames/s). Finishes in well under 8 minutes.
#
#   scripts/device-bench.sh [--prepare] [WIDTHxHEIGHT]     (default 1920x1080)
#
# --prepare builds the release CLI and the release `wgpu` bench and copies both into
# target/device-bin/ (do this where cargo and the crates are, e.g. the dev machine; the GPU
# machine has no network and may have no toolchain). Without --prepare the script uses
# target/device-bin/ if it exists, else builds first (needs cargo). Then it:
#   1. lists the adapters wgpu sees (the first line of the bench says which one it used);
#   2. writes the full-size analytic sphere to target/bench/sphere-full.gltf unless present
#      (`nerf-asset synth sphere --full`, baked on the GPU when one exists);
#   3. runs the criterion bench `wgpu`: per-stage samples/s, then ms per frame at the size,
#      wall time (upload + dispatch + readback) and GPU timestamp time.
# On a GPU machine from this workplace: carry target/device-bin (and .gl for the Vulkan
# loader, see the device README); the script unpacks .gl/*.deb when libvulkan is missing.
# NERF_ASSET_BENCH_SECONDS (default 3) sets criterion's measurement time per benchmark.
set -euo pipefail
cd "$(dirname "$0")/.."

prepare=0
size=1920x1080
for a in "$@"; do
    case "$a" in
        --prepare) prepare=1 ;;
        *x*) size="$a" ;;
        *) echo "usage: $0 [--prepare] [WIDTHxHEIGHT]" >&2; exit 2 ;;
    esac
done
bin=target/device-bin

build() {
    echo "== building release (CLI and the wgpu bench)"
    cargo build --release -p nerf-asset-cli
    local exe
    exe=$(cargo bench -p nerf-asset-wgpu --bench wgpu --no-run --message-format=json 2>/dev/null |
        sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -1)
    [ -n "$exe" ] || { echo "could not find the bench executable" >&2; exit 1; }
    mkdir -p "$bin"
    cp target/release/nerf-asset "$bin/nerf-asset"
    cp "$exe" "$bin/wgpu-bench"
    echo "== prepared $bin ($(du -sh "$bin" | cut -f1)): carry it to the GPU machine"
}

if [ "$prepare" = 1 ]; then
    build
    exit 0
fi
if [ ! -x "$bin/wgpu-bench" ] || [ ! -x "$bin/nerf-asset" ]; then
    command -v cargo >/dev/null || { echo "no $bin and no cargo: run $0 --prepare where cargo is" >&2; exit 1; }
    build
fi

# Vulkan loader and NVIDIA ICD on bare GPU machines.
if ! ldconfig -p 2>/dev/null | grep -q libvulkan && ls .gl/*.deb >/dev/null 2>&1; then
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
fi
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -f "$icd" ] && [ -z "${VK_DRIVER_FILES:-}" ]; then
    export VK_DRIVER_FILES=$icd
fi

echo "== adapters"
"$bin/nerf-asset" adapters || true
if command -v nvidia-smi >/dev/null; then
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
fi

asset=target/bench/sphere-full.gltf
if [ ! -f "$asset" ]; then
    echo "== writing the full-size analytic sphere to $asset"
    mkdir -p target/bench
    timeout 300 "$bin/nerf-asset" synth sphere --full --backend auto -o "$asset"
fi

echo "== criterion bench wgpu (frame size $size)"
export NERF_ASSET_BENCH_ASSET=$asset
export NERF_ASSET_BENCH_SIZES=$size
export NERF_ASSET_BENCH_SECONDS=${NERF_ASSET_BENCH_SECONDS:-3}
timeout 360 "$bin/wgpu-bench" --bench 2>&1 |
    grep -E '^(adapter|wgpu-|SKIPPED)|time:|thrpt:' || true
