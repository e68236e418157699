#!/usr/bin/env bash
# Mutation testing of the lines a change touches: cargo-mutants over `git diff BASE...HEAD`
# (the merge base of BASE and HEAD), each package's own tests.
#   scripts/mutants-diff.sh [BASE]            (default: main)
# Without a change to Rust sources there is nothing to mutate: it says so ("not evaluated") and
# exits 0 without installing anything. With SHOAL_MUTANTS_CI set (as .ci/run does) only the
# pure math is mutated (shoal-core: seconds a mutant; the other crates' tests take minutes, and
# start processes), and with more than SHOAL_MUTANTS_MAX of its mutants (default 60, about five
# minutes) the run is left to be done by hand, which it says; by hand it covers every package.
set -euo pipefail
cd "$(dirname "$0")/.."
base="${1:-main}"
if ! git rev-parse --verify -q "$base^{commit}" >/dev/null; then
    echo "mutation testing of the change: not evaluated (no branch or commit $base to compare with)"
    exit 0
fi
diff="$(mktemp)"
trap 'rm -f "$diff"' EXIT
git diff "$base"...HEAD -- '*.rs' > "$diff"
if [ ! -s "$diff" ]; then
    echo "mutation testing of the change: not evaluated (no Rust source changed since $(git merge-base "$base" HEAD | cut -c1-12))"
    exit 0
fi
scope=(--workspace)
[ -n "${SHOAL_MUTANTS_CI:-}" ] && scope=(-p shoal-core)
scripts/install-mutants.sh
count=$(cargo mutants --in-diff "$diff" "${scope[@]}" --list | wc -l)
max="${SHOAL_MUTANTS_MAX:-60}"
if [ "$count" -eq 0 ]; then
    echo "mutation testing of the change: not evaluated (the change holds no mutable line in ${scope[*]})"
    exit 0
fi
if [ -n "${SHOAL_MUTANTS_CI:-}" ] && [ "$count" -gt "$max" ]; then
    echo "mutation testing of the change: not evaluated here ($count mutants, more than $max); run scripts/mutants-diff.sh $base by hand"
    exit 0
fi
echo "mutation testing of the change: $count mutants in ${scope[*]}"
cargo mutants --in-diff "$diff" "${scope[@]}" -o target/mutants-diff
