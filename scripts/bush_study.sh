#!/usr/bin/env bash
# The resolution study behind docs/bush.md: K(f) and C(f) of both bush models at three
# resolutions, and the same bush with the fluid replaced by rubber (`regions = []`: what
# the method dissipates on its own). One sweep per (scene, resolution); results under
# ${1:-out/bush-study}/<scene>-<cells>/kc.csv. About an hour of one core per stream; the
# two streams run side by side.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/bush-study}
BIN=target/release/eulerbush
FREQ=200,300,400
cargo build --release --quiet
mkdir -p "$OUT"
sweep() { # scene cells tag [sets...]
  local scene=$1 cells=$2 tag=$3; shift 3
  "$BIN" --threads 1 sweep "$scene" --freq $FREQ --set grid.cells="$cells" "$@" \
    --out "$OUT/$tag-$cells" --jobs 1 --quiet > "$OUT/$tag-$cells.log" 2>&1
}
(
  for c in 64 96 128; do sweep bush-model1 $c model1; done
  for c in 64 96 128; do sweep bush-model1 $c solid --set 'regions=[]'; done
) &
(
  for c in 96 128 160; do sweep bush-model2 $c model2; done
  sweep bush-model1 160 solid --set 'regions=[]'
) &
wait
