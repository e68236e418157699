#!/usr/bin/env bash
# Compares the current tree with an older commit on a noisy machine: builds both (the older one
# in a git worktree under $TMPDIR), then runs their criterion benchmarks and `shoal run` in
# alternation, so that both see the same load.
#
#   scripts/bench-compare.sh COMMIT [ROUNDS]
#
# Prints, per round, criterion's [low median high] for the follower-step, the paper and the
# 10 000-follower fleet steps and the 550 s paper run with CSV, then min/median of ten
# `shoal run -q --no-figures` per binary.
set -euo pipefail
old=${1:?usage: scripts/bench-compare.sh COMMIT [ROUNDS]}
rounds=${2:-2}
root=$(cd "$(dirname "$0")/.." && pwd)
tmp=${TMPDIR:-/tmp}
wt="$tmp/shoal-bench-$old"
filter='single/follower|fleet_step/5$|fleet_step/10000|paper_550s/csv'

build() { # DIR TARGET_DIR -> prints the bench executable
    (cd "$1" && CARGO_TARGET_DIR="$2" cargo build --release -p shoal-cli >&2 &&
        CARGO_TARGET_DIR="$2" cargo bench -p shoal-sim --bench step --no-run 2>&1 |
        sed -n 's/.*Executable .*(\(.*\)).*/\1/p' | tail -1)
}

[ -d "$wt" ] || git -C "$root" worktree add -f "$wt" "$old" >&2
old_bench=$(build "$wt" "$tmp/shoal-bench-target-$old")
old_bench=$(cd "$wt" && realpath "$old_bench")
new_bench=$(build "$root" "$root/target")
new_bench=$(cd "$root" && realpath "$new_bench")
old_bin="$tmp/shoal-bench-target-$old/release/shoal"
new_bin="$root/target/release/shoal"

runs() { # BINARY -> min and median wall of ten paper runs
    local d
    d=$(mktemp -d)
    (cd "$d" && for _ in $(seq 10); do
        /usr/bin/time -f %e "$1" run -q --no-figures 2>&1 >/dev/null | tail -1
    done) | sort -n | awk '{a[NR]=$1} END {printf "min %s s, median %s s\n", a[1], a[int((NR+1)/2)]}'
    rm -rf "$d"
}

for r in $(seq "$rounds"); do
    for side in old new; do
        if [ $side = old ]; then b=$old_bench; s=$old_bin; else b=$new_bench; s=$new_bin; fi
        echo "== round $r, $side"
        "$b" --bench "$filter" --measurement-time 4 --warm-up-time 1 2>&1 |
            grep -E '^(single|fleet|paper)|time:' | grep -v '%' || true
        echo "shoal run -q --no-figures: $(runs "$s")"
    done
done
