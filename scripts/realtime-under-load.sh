#!/usr/bin/env bash
# The real-time tests of shoal-net, RUNS times, each with both cores kept busy by two spinning
# processes (the load of a shared CI machine). Prints one line per run and the count that passed;
# exits non-zero if any failed. Logs of failed runs are kept in target/realtime-under-load/.
#   scripts/realtime-under-load.sh [RUNS]     (default: 20)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-20}"
bin=$(cargo test -p shoal-net --test realtime --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "realtime":
        print(m["executable"])')
logs=target/realtime-under-load
mkdir -p "$logs"
passed=0
for i in $(seq 1 "$runs"); do
    (while :; do :; done) & spin1=$!
    (while :; do :; done) & spin2=$!
    start=$(date +%s)
    if (cd crates/shoal-net && "$bin" --test-threads 1) > "$logs/run$i.log" 2>&1; then
        result=pass; passed=$((passed + 1)); rm -f "$logs/run$i.log"
    else
        result="FAIL (log: $logs/run$i.log)"
    fi
    kill "$spin1" "$spin2"; wait "$spin1" "$spin2" 2>/dev/null || true
    echo "run $i: $result in $(($(date +%s) - start)) s"
done
echo "$passed of $runs runs passed with both cores busy"
[ "$passed" -eq "$runs" ]
