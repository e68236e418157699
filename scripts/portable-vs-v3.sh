#!/usr/bin/env bash
# Builds shoal twice — for x86-64-v3 (the workspace default, .cargo/config.toml) and portable
# (an empty RUSTFLAGS, in target/portable) — runs the paper scenario with each and compares
# timeseries.csv byte for byte and the summary's metrics (summary.json also holds wall times).
# Exit 0 when they are identical.
#   scripts/portable-vs-v3.sh [--release] [HORIZON]     (default: dev profile, the scenario's 550 s)
set -euo pipefail
cd "$(dirname "$0")/.."
profile=debug
build=()
if [ "${1:-}" = "--release" ]; then
    profile=release
    build=(--release)
    shift
fi
horizon=()
[ $# -ge 1 ] && horizon=(--horizon "$1")
cargo build "${build[@]}" -q -p shoal-cli
RUSTFLAGS= CARGO_TARGET_DIR=target/portable cargo build "${build[@]}" -q -p shoal-cli
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
target/$profile/shoal run "${horizon[@]}" --no-figures -q --out "$out/v3"
target/portable/$profile/shoal run "${horizon[@]}" --no-figures -q --out "$out/portable"
cmp "$out/v3/timeseries.csv" "$out/portable/timeseries.csv"
python3 - "$out" <<'PY'
import json, sys
a = json.load(open(f"{sys.argv[1]}/v3/summary.json"))["metrics"]
b = json.load(open(f"{sys.argv[1]}/portable/summary.json"))["metrics"]
sys.exit(0 if a == b else "summary.json metrics differ between the v3 and the portable build")
PY
echo "v3 and portable $profile builds: timeseries.csv ($(wc -l < "$out/v3/timeseries.csv") lines) and the summary metrics identical"
