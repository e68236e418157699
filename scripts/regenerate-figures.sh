#!/usr/bin/env bash
# Regenerates the figures shown in README.md and docs/results.md from a full run of the
# embedded paper scenario.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --quiet -- run --quiet --out results
mkdir -p docs/figures
for f in fig4_trajectories fig5_containment_error fig6_estimation_error fig7_disturbance_observer fig8_control_inputs hull_distance; do
  cp "results/$f.png" docs/figures/
done
cp results/fleet.gif docs/figures/
echo "docs/figures/ updated from results/"
