#!/usr/bin/env bash
# Wall-clock comparison of `shoal run -q --no-figures` (the paper scenario, 550 s, CSV at 10 Hz)
# between shoal binaries on a noisy machine: one run of each binary in turn, RUNS times, so that
# every binary sees the same minutes of load; then min / median / max per binary.
#
#   scripts/wall-ab.sh RUNS BINARY...      e.g. scripts/wall-ab.sh 10 /tmp/shoal-old target/release/shoal
#
# Repeat it a few times: on this project's shared VM one round's median moves by 10-30 %.
set -euo pipefail
runs=${1:?usage: scripts/wall-ab.sh RUNS BINARY...}
shift
[ $# -ge 1 ] || { echo "usage: scripts/wall-ab.sh RUNS BINARY..." >&2; exit 2; }
bins=()
for b in "$@"; do bins+=("$(realpath "$b")"); done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for _ in $(seq "$runs"); do
    for i in "${!bins[@]}"; do
        start=$(date +%s%N)
        (cd "$work" && "${bins[$i]}" run -q --no-figures --out "$work/out" >/dev/null 2>&1)
        end=$(date +%s%N)
        echo "$i $(( (end - start) / 1000 ))" >>"$work/times"
    done
done
for i in "${!bins[@]}"; do
    awk -v i="$i" '$1 == i { print $2 / 1e6 }' "$work/times" | sort -n |
        awk -v name="${bins[$i]}" '{ a[NR] = $1 }
            END { med = (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2
                  printf "%s: n=%d  min %.3f s  median %.3f s  max %.3f s\n", name, NR, a[1], med, a[NR] }'
done
