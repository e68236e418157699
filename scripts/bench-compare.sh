#!/usr/bin/env bash
# Compares the current tree with an older commit on a noisy machine: builds both (the older one
# in a git worktree under $TMPDIR), then runs their criterion benchmarks and `shoal run` in
# alternation, so that both see the same load.
#
#   scripts/bench-compare.sh COMMIT [ROUNDS]
#
# Prints, per round, criterion's [low median high] for the follower-step, the paper and the
# 10 000-follower fleet steps and the 550 s paper run with CSV, then min/median/max of ten
# `shoal run -q --no-figures` per binary, run by run in turn (scripts/wall-ab.sh).
#
# The older commit's worktree and build (≈ 1.5 GB) are removed at the end; KEEP_BUILD=1 keeps
# them for the next comparison (left-over builds fill a shared disk, and the next build fails
# with "No space left on device").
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

cleanup() {
    if [ "${KEEP_BUILD:-0}" != 1 ]; then
        git -C "$root" worktree remove --force "$wt" 2>/dev/null || rm -rf "$wt"
        rm -rf "$tmp/shoal-bench-target-$old"
    fi
}
trap cleanup EXIT
[ -d "$wt" ] || git -C "$root" worktree add -f "$wt" "$old" >&2
old_bench=$(build "$wt" "$tmp/shoal-bench-target-$old")
old_bench=$(cd "$wt" && realpath "$old_bench")
new_bench=$(build "$root" "$root/target")
new_bench=$(cd "$root" && realpath "$new_bench")
old_bin="$tmp/shoal-bench-target-$old/release/shoal"
new_bin="$root/target/release/shoal"

for r in $(seq "$rounds"); do
    for side in old new; do
        if [ $side = old ]; then b=$old_bench; else b=$new_bench; fi
        echo "== round $r, $side"
        "$b" --bench "$filter" --measurement-time 4 --warm-up-time 1 2>&1 |
            grep -E '^(single|fleet|paper)|time:' | grep -v '%' || true
    done
    echo "== round $r, shoal run -q --no-figures (old, then new)"
    "$root/scripts/wall-ab.sh" 10 "$old_bin" "$new_bin"
done
