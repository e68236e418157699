#!/usr/bin/env bash
# What a formula disturbance costs against the built-in model: a generated 16-follower fleet
# with the paper's disturbance (`model = "paper"`), and the same fleet with that disturbance
# written as formulas. Prints the stepping thread's instructions per fleet step of each (the
# difference between a 30 s and a 10 s run over 20 000 steps, so that loading the scenario does
# not count) and their ratio. Needs valgrind (scripts/instructions.sh).
#
#   scripts/formula-cost.sh [SHOAL_BINARY]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=$(realpath "${1:-$root/target/release/shoal}")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin" gen fleet --followers 16 --horizon 400 --seed 1 -o "$work/builtin.toml" >/dev/null 2>&1
python3 - "$work" <<'PY'
import sys
work = sys.argv[1]
text = open(f"{work}/builtin.toml").read()
old = '[disturbance]\nmodel = "paper"\nscale = 1.0\n'
assert old in text, "the generated fleet no longer has the paper disturbance"
channels = {
    "u": "0.5*sgn(u) + 0.6*cos(t/60) + 0.7*sin(t/70)",
    "v": "0.3*sgn(v) + 0.2*cos(t/60) + 0.3*sin(t/70)",
    "w": "0.2*sgn(w) + 0.6*cos(t/60) + 0.8*sin(t/70)",
    "q": "0.6*sgn(q) + 0.5*cos(t/60) + 0.5*sin(t/70)",
    "r": "0.4*sgn(r) + 0.5*cos(t/60) + 0.2*sin(t/70)",
}
new = '[disturbance]\nmodel = "formula"\n' + "".join(f'{k} = "{v}"\n' for k, v in channels.items())
open(f"{work}/formula.toml", "w").write(text.replace(old, new))
PY
per_step() {
    local a b
    a=$("$root/scripts/instructions.sh" 10 "$bin" "$1" | awk '/^thread 01/ { print $3 }')
    b=$("$root/scripts/instructions.sh" 30 "$bin" "$1" | awk '/^thread 01/ { print $3 }')
    echo $(( (b - a) / 20000 ))
}
builtin=$(per_step "$work/builtin.toml")
formula=$(per_step "$work/formula.toml")
echo "stepping thread, instructions per fleet step: built-in $builtin, formula $formula"
awk -v a="$builtin" -v b="$formula" 'BEGIN { printf "formula / built-in: %.2f\n", b / a }'
