#!/usr/bin/env bash
# Whole-command timings of the speed issues, as a user runs them: README's first command
# (`render` 800 x 800 of the committed demo torus, CPU, 2 threads: trained-like content at
# about 9.8 network samples per ray), the same of the fitted fixture (7.3 samples a ray) and,
# when it exists, the fitted Duck, `render` 800 x 800 of the full-size sphere (CPU, 2
# threads), `inspect` of the full-size random asset (wall time and
# peak RSS), and `bench`'s full query on 1M points of that asset. Each command runs RUNS
# times (default 7); the script prints every run and the median.
#
#   scripts/perf-commands.sh            # builds the release CLI and the assets if missing
#   RUNS=11 scripts/perf-commands.sh
#   BIN=/tmp/old/nerf-asset scripts/perf-commands.sh   # a saved CLI (no build): A/B runs
#
# Assets (written once under target/perf, ~37 and ~128 MiB):
#   nerf-asset synth sphere --full -o target/perf/sphere-full.gltf
#   nerf-asset synth random --full -o target/perf/full.gltf
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-7}
if [ -z "${BIN:-}" ]; then
  BIN=target/release/nerf-asset
  cargo build --release -q
fi
mkdir -p target/perf
[ -f target/perf/sphere-full.gltf ] || $BIN synth sphere --full -o target/perf/sphere-full.gltf
[ -f target/perf/full.gltf ] || $BIN synth random --full -o target/perf/full.gltf
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

median() { sort -g | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }
# The render phase of a `--timings` line in ms (it prints "render 418 ms" or "render 1.23 s").
phase_ms() { grep -o 'render [0-9.]* m\?s' | head -1 | awk '{ print ($3 == "s") ? $2 * 1000 : $2 }'; }

# render_runs LABEL ASSET NAME: RUNS 800 x 800 cpu renders of ASSET, each run's wall time and
# render phase, then their medians (kept in $OUT/NAME_wall and $OUT/NAME_phase).
render_runs() {
  echo "== render 800 x 800, $1, cpu (2 threads): wall s, render phase ms"
  for i in $(seq "$RUNS"); do
    /usr/bin/time -f "%e" -o "$OUT/t" $BIN render "$2" -o "$OUT/r.png" \
      --force --width 800 --height 800 --backend cpu --timings 2>"$OUT/err" >"$OUT/log"
    wall=$(cat "$OUT/t")
    phase=$(phase_ms <"$OUT/err")
    echo "run $i: wall $wall s, render $phase ms; $(grep timings "$OUT/err")"
    echo "$wall" >>"$OUT/$3_wall"
    echo "$phase" >>"$OUT/$3_phase"
  done
  echo "median: wall $(median <"$OUT/$3_wall") s, render phase $(median <"$OUT/$3_phase") ms"
}
render_runs "demo torus (README's first command)" fixtures/demo/torus.gltf demo
render_runs "fitted checker sphere (fixtures/valid/checker-fit.gltf)" fixtures/valid/checker-fit.gltf fitted
# The fitted Duck (issue 25's fitted-asset target) when scripts/fit-figures.sh has made it:
#   RUNS=duck-default-300 scripts/fit-figures.sh
DUCK=target/fit-figures/duck-default-300.gltf
if [ -f "$DUCK" ]; then
  render_runs "fitted Duck (default preset, 300 s)" "$DUCK" duck
else
  echo "== (skipped: no $DUCK; RUNS=duck-default-300 scripts/fit-figures.sh makes it)"
fi
render_runs "full-size sphere" target/perf/sphere-full.gltf render

echo "== inspect, full-size random asset: wall s, peak RSS MiB"
for i in $(seq "$RUNS"); do
  /usr/bin/time -f "%e %M" -o "$OUT/t" $BIN inspect target/perf/full.gltf >/dev/null 2>&1
  read -r wall rss <"$OUT/t"
  echo "run $i: wall $wall s, peak RSS $((rss / 1024)) MiB"
  echo "$wall" >>"$OUT/inspect_wall"
  echo "$((rss / 1024))" >>"$OUT/inspect_rss"
done
echo "median: wall $(median <"$OUT/inspect_wall") s, peak RSS $(median <"$OUT/inspect_rss") MiB"

echo "== bench --points 1000000, full-size random asset, cpu: the query stage"
for i in $(seq "$RUNS"); do
  $BIN bench target/perf/full.gltf --backend cpu --points 1000000 --reps 3 2>/dev/null |
    grep -i 'query' | head -3 | sed "s/^/run $i: /"
done
