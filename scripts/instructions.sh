#!/usr/bin/env bash
# Instruction counts of a paper run per thread, with callgrind: the stable measure of the step
# loop's cost on a machine whose wall-clock timings move by tens of percent (docs/performance.md).
# Needs valgrind.
#
#   scripts/instructions.sh [HORIZON] [SHOAL_BINARY] [SCENARIO]
#
# (the paper scenario unless SCENARIO is given; its dt must be 1 ms for the per-step figure)
#
# Prints, per thread, the instructions executed and their number per fleet step; thread 1 is
# the stepping thread (followers, metrics), the others the leaders' feed and the recorder.
set -euo pipefail
horizon=${1:-110}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${2:-$root/target/release/shoal}
scenario=()
[ -n "${3:-}" ] && scenario=("$(realpath "$3")")
[ -x "$bin" ] || (cd "$root" && cargo build --release -p shoal-cli)
bin=$(realpath "$bin") # the run below starts in a scratch directory
command -v valgrind >/dev/null || { echo "valgrind is not installed" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(cd "$work" && valgrind --tool=callgrind --separate-threads=yes \
    --callgrind-out-file="$work/cg.out" "$bin" run "${scenario[@]}" -q --no-figures --horizon "$horizon" \
    >/dev/null 2>&1)
steps=$(awk -v h="$horizon" 'BEGIN { printf "%d", h / 0.001 + 1 }')
for f in "$work"/cg.out-*; do
    total=$(callgrind_annotate "$f" 2>/dev/null | awk '/PROGRAM TOTALS/ { gsub(",", "", $1); print $1 }')
    echo "thread ${f##*-}: $total instructions, $((total / steps)) per fleet step ($steps steps)"
done
