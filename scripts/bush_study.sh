#!/usr/bin/env bash
# The resolution study behind docs/bush.md: K(f) and C(f) of both bush models at three
# resolutions, and the same bush with the fluid replaced by rubber (`regions = []`: what
# the method dissipates on its own). One sweep per (scene, resolution), results under
# ${1:-out/bush-study}/<tag>-<cells>/kc.csv. The hydro bushes run 6 periods and fit the
# last 4 (their fluid takes two periods to settle, docs/bush.md); the all-rubber bush
# settles within the first period and runs the presets' 3. Two streams side by side, about
# an hour on the 2-core machine (the longer stream, model 2, took 58 minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/bush-study}
FREQ=200,300,400
cargo build --release --quiet
mkdir -p "$OUT"
# a copy, so that a rebuild while the study runs does not swap the binary under it
BIN="$OUT/eulerbush-bin"
cp target/release/eulerbush "$BIN"
sweep() { # scene cells tag [sets...]
  local scene=$1 cells=$2 tag=$3; shift 3
  "$BIN" --threads 1 sweep "$scene" --freq $FREQ --set grid.cells="$cells" "$@" \
    --out "$OUT/$tag-$cells" --jobs 1 --quiet > "$OUT/$tag-$cells.log" 2>&1
}
HYDRO=(--periods 6 --set drive.skip_periods=2)
(
  for c in 64 96 128; do sweep bush-model1 $c model1 "${HYDRO[@]}"; done
  for c in 64 96 128; do sweep bush-model1 $c solid --set 'regions=[]'; done
) &
(
  for c in 96 128 160; do sweep bush-model2 $c model2 "${HYDRO[@]}"; done
) &
wait
