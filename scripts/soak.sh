#!/usr/bin/env bash
# Soak: the real-time fleet at 100 Hz over the acoustic network model for MINUTES (default 10):
# the resident memory of every process a minute in (or a quarter of the way) and just before
# the end, the agents' tick lateness and what every link carried. Usage: scripts/soak.sh [MINUTES]
# (SHOAL=path/to/shoal to use another binary; build with `cargo build --release` first).
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=${1:-10}
bin=${SHOAL:-target/release/shoal}
horizon=$((minutes * 60))
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$bin" fleet scenarios/acoustic.toml --clock real-time --dt 0.01 --horizon "$horizon" \
    --out "$out/soak" --no-figures -q 2> "$out/fleet.err" &
fleet=$!
rss() { ps --ppid "$fleet" -o rss=,args=; }
first=$((horizon < 240 ? horizon / 4 : 60))
sleep "$first"
rss > "$out/rss.start"
sleep $((horizon - first - 5))
rss > "$out/rss.end"
wait "$fleet" || { echo "shoal fleet failed:"; tail -20 "$out/fleet.err"; exit 1; }
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
def rss(path):
    d = {}
    for line in open(path):
        kib, *args = line.split()
        name = args[args.index("--vehicle") + 1] if "--vehicle" in args else args[1]
        d[name] = int(kib)
    return d
start, end = rss(f"{out}/rss.start"), rss(f"{out}/rss.end")
print("process   RSS early (KiB)   RSS at the end (KiB)")
for name in sorted(start):
    print(f"{name:9} {start[name]:15} {end.get(name, 0):20}")
s = json.load(open(f"{out}/soak/summary.json"))
report = s["network"]["report"]
print("\ntick lateness (µs): process p50 p99 max")
for name, l in report["tick_lateness"]:
    print(f"  {name:9} {l['p50_us']:8.0f} {l['p99_us']:8.0f} {l['max_us']:8.0f}")
links = [l for l in report["links"] if l["to"].startswith("F")]
tot = lambda f: sum(f(l) for l in links)
print(f"\nlinks into followers: {len(links)}; real network: accepted {tot(lambda l: l['stats']['accepted'])}, "
      f"late {tot(lambda l: l['stats']['late'])}, stale {tot(lambda l: l['stats']['stale'])}, "
      f"lost {tot(lambda l: l['stats']['lost'])}, malformed {tot(lambda l: l['stats']['malformed'])}")
model = [l["model"] for l in links if l.get("model")]
print(f"model: sent {sum(m['sent'] for m in model)}, delivered {sum(m['delivered'] for m in model)}, "
      f"lost {sum(m['lost'] for m in model)}")
held = report["held_steps"]
print("collector: steps analysed with a follower's telemetry missing:", dict(held))
f = s["metrics"]["followers"]
print("final hull distance (m):", {x["name"]: x["final_hull_distance"] for x in f})
PY
