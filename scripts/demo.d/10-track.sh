#!/usr/bin/env bash
# Stage 1 of the main job: track the bundled sample drop tests into one bounce dataset, and show the
# accuracy against their known truth beside the thesis's procedure (binarize, subtract, finite differences).
set -euo pipefail
samples="$COR_SOURCE/data_samples/frames"
out="$DEMO_OUT/track"
"$COR" track-batch "$samples/manifest.csv" --out "$out" --quiet --force
echo
echo "accuracy against the samples' truth (ours | thesis mode):"
for seq in glass_steel_h005 glass_steel_h020 glass_steel_h060; do
  ours=$("$COR" track "$samples/$seq" --fps 4000 --mm-per-px 0.1 --out "$out/$seq" --quiet \
           --truth "$samples/$seq/truth.json" | grep -E "^  bounce [0-9]+:" | sed 's/^  //')
  thesis=$("$COR" track "$samples/$seq" --fps 4000 --mm-per-px 0.1 --out "$out/thesis_mode/$seq" --mode thesis \
           --quiet --truth "$samples/$seq/truth.json" | grep -E "^  bounce [0-9]+:" | sed 's/^  bounce [0-9]*: //')
  echo "  $seq: $ours"
  echo "  $(printf '%*s' ${#seq} '')  thesis mode: $thesis"
done
echo "plots: $out/<experiment>/trajectory.png; dataset for the fit: $out/dataset.csv"
