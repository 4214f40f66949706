#!/usr/bin/env bash
# The fit issues' quality/time figures on ../shared/data (never committed): the Duck distilled
# (unlit, 20 held-out 400 x 400 orbit views) and lego trained from its photos (scored on its
# test views), each for several time budgets. Writes target/fit-figures/*.json (the fits'
# --report) and prints one line per run. Run on an idle machine; about 30 minutes.
#
#   scripts/fit-figures.sh                    # all runs
#   RUNS="duck-small-60" scripts/fit-figures.sh
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-../shared/data}
BIN=target/release/nerf-asset
cargo build --release -q -p nerf-asset-cli
OUT=target/fit-figures
mkdir -p "$OUT"
RUNS=${RUNS:-"duck-small-15 duck-small-60 duck-default-15 duck-default-60 duck-default-300 lego-small-60 lego-default-300 lego-default-600"}
for run in $RUNS; do
  IFS=- read -r what preset seconds <<<"$run"
  case $what in
    duck) $BIN fit mesh "$DATA/meshes/Duck.glb" -o "$OUT/$run.gltf" --force --preset "$preset" \
            --seconds "$seconds" --eval-views 20 --eval-size 400 --report "$OUT/$run.json" ;;
    lego) $BIN fit images "$DATA/lego-400/transforms_train.json" \
            --test "$DATA/lego-400/transforms_test.json" --views 20 -o "$OUT/$run.gltf" --force \
            --preset "$preset" --seconds "$seconds" --report "$OUT/$run.json" ;;
  esac
done
