#!/usr/bin/env bash
# Does the size of the Munk moment tell the runs of the paper sweep that pitch over from those
# that do not? Runs each of its 200 draws for 10 s with the printed (linear) virtual control and
# prints, for both groups, the quantiles of each run's largest Munk moment |(m33 − m11) u w| (the
# true masses of its draw), surge |u| and pitch |θ| over any follower, up to the earliest flip of
# all runs (docs/paper.md, "Pitching over").
#   scripts/pitch-over-munk.sh [SHOAL]       (default: target/release/shoal, built if missing)
set -euo pipefail
cd "$(dirname "$0")/.."
shoal="${1:-target/release/shoal}"
[ -x "$shoal" ] || cargo build --release --quiet -p shoal-cli
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for k in $(seq 0 199); do
    # a run that pitches over exits 1 and keeps its partial data in $out/sK.diverged
    "$shoal" run scenarios/paper-sweep.toml --sweep-seed "$k" --horizon 10 --record-every 0.02 \
        --no-figures --quiet --out "$out/s$k" > /dev/null 2> "$out/s$k.log" ||
        test -f "$out/s$k.diverged/timeseries.csv"
done
python3 - "$out" <<'PY'
import csv, os, re, sys
out = sys.argv[1]
runs = []
for k in range(200):
    flipped = os.path.exists(f"{out}/s{k}.diverged")
    path = f"{out}/s{k}.diverged/timeseries.csv" if flipped else f"{out}/s{k}/timeseries.csv"
    scale = float(re.search(r"true masses ×([0-9.]+)", open(f"{out}/s{k}.log").read()).group(1))
    with open(path) as f:
        rows = csv.reader(f)
        head = next(rows)
        col = {name: i for i, name in enumerate(head)}
        followers = sorted({n.split(".")[0] for n in head if n.endswith(".u")})
        series = [[float(x) if x else float("nan") for x in r] for r in rows]
    runs.append((flipped, scale, followers, col, series))
# up to the earliest flip of all runs: the same window for both groups
t_flip = min(s[-1][0] for flipped, _, _, _, s in runs if flipped)
def peaks(scale, followers, col, series):
    munk = surge = pitch = 0.0
    for r in series:
        if r[0] >= t_flip:
            break
        for f in followers:
            u, w, th = r[col[f + ".u"]], r[col[f + ".w"]], r[col[f + ".theta"]]
            munk = max(munk, abs(scale * 180.0 * u * w))
            surge = max(surge, abs(u))
            pitch = max(pitch, abs(th))
    return munk, surge, pitch
def q(a, p):
    a = sorted(a)
    return a[round(p * (len(a) - 1))]
print(f"over t < {t_flip:g} s (the last recorded step before the earliest flip);"
      " min / p10 / p50 / p90 / max over the runs")
print("| runs | count | max Munk moment (N·m) | max surge (m/s) | max pitch (°) |")
print("|---|---|---|---|---|")
for label, want in (("pitch over", True), ("do not", False)):
    group = [peaks(*r[1:]) for r in runs if r[0] == want]
    cells = []
    for i, unit in ((0, 1.0), (1, 1.0), (2, 57.29577951308232)):
        v = [g[i] * unit for g in group]
        cells.append(" / ".join(f"{q(v, p):.{0 if i != 1 else 2}f}" for p in (0.0, 0.1, 0.5, 0.9, 1.0)))
    print(f"| {label} | {len(group)} | " + " | ".join(cells) + " |")
PY
