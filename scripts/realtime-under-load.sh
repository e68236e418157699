#!/usr/bin/env bash
# The tests that run on the wall clock, RUNS times, each with both cores kept busy by two
# spinning processes (the load of a shared CI machine): shoal-net's real-time fleets
# (tests/realtime.rs), its agents driving an external plant (tests/external_plant.rs), and the
# supervised fleets of OS processes (shoal-cli's tests/fleet_supervision.rs). Prints one line per
# run and the count that passed; exits non-zero if any failed. Logs of failed runs are kept in
# target/realtime-under-load/.
#   scripts/realtime-under-load.sh [RUNS]        (default: 20)
#   TESTS="shoal-net:realtime" scripts/realtime-under-load.sh 5    (a subset, PACKAGE:TEST ...)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-20}"
tests="${TESTS:-shoal-net:realtime shoal-net:external_plant shoal-cli:fleet_supervision}"
# the test binary of PACKAGE:TEST, built if need be
binary() {
    local package="${1%%:*}" test="${1##*:}"
    cargo test -p "$package" --test "$test" --no-run --message-format=json 2>/dev/null |
        python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == sys.argv[1]:
        print(m["executable"])' "$test"
}
declare -A bins dirs
for t in $tests; do
    bins[$t]=$(binary "$t")
    [ -n "${bins[$t]}" ] || { echo "no test binary for $t" >&2; exit 2; }
    dirs[$t]="crates/${t%%:*}"
done
logs=target/realtime-under-load
mkdir -p "$logs"
passed=0
for i in $(seq 1 "$runs"); do
    (while :; do :; done) & spin1=$!
    (while :; do :; done) & spin2=$!
    start=$(date +%s)
    result=pass
    for t in $tests; do
        log="$logs/run$i-${t##*:}.log"
        if (cd "${dirs[$t]}" && "${bins[$t]}" --test-threads 1) > "$log" 2>&1; then
            rm -f "$log"
        else
            result="FAIL (log: $log)"
        fi
    done
    [ "$result" = pass ] && passed=$((passed + 1))
    kill "$spin1" "$spin2"; wait "$spin1" "$spin2" 2>/dev/null || true
    echo "run $i: $result in $(($(date +%s) - start)) s"
done
echo "$passed of $runs runs passed with both cores busy"
[ "$passed" -eq "$runs" ]
