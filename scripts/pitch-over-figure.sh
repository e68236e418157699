#!/usr/bin/env bash
# docs/figures/pitch_over.png: seed 11 of the paper sweep, where F1 pitches over with the
# linear virtual control, run again with the bounded one (docs/paper.md, "Pitching over").
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cargo build --release --quiet -p shoal-cli -p shoal-plot --example pitch_over
shoal=target/release/shoal
# the linear run fails (exit 1) and keeps its partial data in $out/linear.diverged
"$shoal" run scenarios/paper-sweep.toml --sweep-seed 11 --horizon 8 --record-every 0.01 \
    --no-figures --quiet --out "$out/linear" || test -f "$out/linear.diverged/timeseries.csv"
"$shoal" run scenarios/paper-sweep.toml --sweep-seed 11 --horizon 8 --record-every 0.01 \
    --virtual-control bounded --no-figures --quiet --out "$out/bounded"
# seed 11 draws true masses ×0.8825: m33 − m11 = 0.8825 · (300 − 120)
mkdir -p docs/figures
target/release/examples/pitch_over F1 158.85 300 docs/figures/pitch_over.png \
    "linear (as printed)=$out/linear.diverged/timeseries.csv" \
    "bounded virtual control=$out/bounded/timeseries.csv"
