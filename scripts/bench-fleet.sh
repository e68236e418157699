#!/usr/bin/env bash
# Lock-step throughput and one-way message latency of `shoal fleet` (one OS process per vehicle,
# Zenoh peer-to-peer mesh on loopback) for 5 followers (the paper) and 20 (a generated fleet).
# Usage: scripts/bench-fleet.sh [SECONDS_SIMULATED]   (default 5 s = 5 000 lock-step steps)
set -euo pipefail
cd "$(dirname "$0")/.."
horizon="${1:-5}"
cargo build --release --quiet
shoal=target/release/shoal
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$shoal" gen fleet --followers 20 --leaders 4 --seed 1 --horizon "$horizon" -o "$work/fleet20.toml"
for case in "paper:" "fleet20:$work/fleet20.toml"; do
    name="${case%%:*}"
    file="${case#*:}"
    "$shoal" fleet $file --horizon "$horizon" --no-figures -q --out "$work/$name" 2>/dev/null >/dev/null
    python3 - "$work/$name/summary.json" "$name" <<'PY'
import json, sys, statistics
s = json.load(open(sys.argv[1]))
net = s["network"]
links = [l for l in net["report"]["links"] if l.get("latency")]
p50 = statistics.median(l["latency"]["p50_us"] for l in links)
p99 = max(l["latency"]["p99_us"] for l in links)
print(f"{sys.argv[2]:>8}: {net['processes']:2d} processes, {net['steps_per_second']:7.0f} lock-step steps/s, "
      f"one-way latency: median link p50 {p50:5.0f} µs, worst link p99 {p99:6.0f} µs ({len(links)} links)")
PY
done
