#!/usr/bin/env bash
# Regenerates the bundled sample drop tests (deterministic: fixed seeds). Usage: make_samples.sh COR_BINARY
# A 4 mm glass bead (2500 kg/m^3, transparent: bright centre) dropped on a steel plate from 0.05, 0.2
# and 0.6 m; its COR follows the thesis's law for glass on steel (Table 6.2, band 2, E* = 57.0 GPa:
# C1 = 1, C2* = 0.6966, C3 = 2.43, C4 = 2.111). Camera: 4000 fps, exposure 1/10000 s, 0.1 mm/px,
# 128 x 400 px crop, plate band of 30 rows, noise sigma 3 grey levels, flicker 2%, vignetting 10%.
# Frames run from about 12 ms before the first impact (or 2 frames before the bead enters the view) for
# 110 frames, 8-bit PNG. truth.json beside the frames holds the true bounces and centres.
set -euo pipefail
cor=${1:?usage: make_samples.sh COR_BINARY}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
law="logistic:1,0.6966,2.43,2.111"
seed=11
for height in 0.05 0.20 0.60; do
  start=$(python3 -c "
from math import sqrt
g, h, fps, view = 9.81, $height, 4000.0, (400 - 30) * 0.1e-3
t_impact = sqrt(2 * h / g)
t_enter = sqrt(2 * max(0.0, h - view) / g) - 2 / fps
print(max(t_enter, t_impact - 0.012))")
  name="glass_steel_h${height/./}"
  rm -rf "$here/$name"
  "$cor" synth --out "$here/$name" --height-m "$height" --diameter-mm 4 --density 2500 --cor "$law" \
    --width 128 --height 400 --mm-per-px 0.1 --plate-rows 30 --fps 4000 --exposure-s 0.0001 \
    --start-s "$start" --frames 110 --noise 3 --flicker 0.02 --vignetting 0.1 --transparent \
    --format png --seed $((seed++)) --quiet
done
