#!/usr/bin/env bash
# Where one function of the stepping thread spends its instructions: a callgrind run of the
# paper scenario (or SCENARIO) recording every instruction executed, joined with the binary's
# disassembly and line tables. Prints, per fleet step, the function's instructions by kind
# (vector arithmetic, shuffles, scalar arithmetic, moves to and from the stack, other memory
# moves, integer and control), its most executed mnemonics, and its instructions by source
# line: the line of the function's own file that the work was inlined from (its calls inlined
# from that file followed inwards) and the line that did it (the innermost inlined frame).
# Needs valgrind, binutils and python3.
#
#   scripts/instruction-mix.sh FUNCTION [HORIZON] [SHOAL_BINARY] [SCENARIO]
#
# FUNCTION is the end of a symbol's demangled name, e.g. `LaneSet::step`,
# `Fleet::step_inner`, `Follower::step`. The run's dt must be 1 ms for the per-step figures.
set -euo pipefail
function=${1:?"usage: scripts/instruction-mix.sh FUNCTION [HORIZON] [SHOAL_BINARY] [SCENARIO]"}
horizon=${2:-20}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${3:-$root/target/release/shoal}
scenario=()
[ -n "${4:-}" ] && scenario=("$(realpath "$4")")
[ -x "$bin" ] || (cd "$root" && cargo build --release -p shoal-cli)
bin=$(realpath "$bin")
for tool in valgrind objdump addr2line nm python3; do
    command -v "$tool" >/dev/null || { echo "$tool is not installed" >&2; exit 1; }
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(cd "$work" && valgrind --tool=callgrind --dump-instr=yes --separate-threads=yes \
    --callgrind-out-file="$work/cg.out" "$bin" run "${scenario[@]}" -q --no-figures \
    --horizon "$horizon" --out "$work/out" >/dev/null 2>&1)
nm -S -C --defined-only "$bin" | awk '$3 ~ /^[tTwW]$/' >"$work/symbols"
steps=$(awk -v h="$horizon" 'BEGIN { printf "%d", h / 0.001 + 1 }')
python3 - "$work/cg.out-01" "$work/symbols" "$bin" "$function" "$steps" <<'PY'
import bisect, collections, re, subprocess, sys

profile, symbols, binary, wanted, steps = sys.argv[1:6]
steps = int(steps)

# self cost per instruction address (positions: instr line; a `calls=` line is followed by the
# call's inclusive cost, which is not the caller's own)
cost = collections.Counter()
addr, after_call = 0, False
for line in open(profile):
    if not line or line[0] not in "0123456789+-*":
        after_call = line.startswith("calls=")
        continue
    fields = line.split()
    a = fields[0]
    if a.startswith("0x"):
        addr = int(a, 16)
    elif a[0] in "+-":
        d = int(a[1:], 16) if a[1:].startswith("0x") else int(a[1:])
        addr = addr + d if a[0] == "+" else addr - d
    elif a != "*":
        addr = int(a)
    if after_call:
        after_call = False
        continue
    if len(fields) > 2:
        cost[addr] += int(fields[2])

found = []
for line in open(symbols):
    parts = line.split(None, 3)
    if len(parts) == 4 and parts[3].strip().endswith(wanted):
        found.append((int(parts[0], 16), int(parts[1], 16), parts[3].strip()))
found = [f for f in found if any(f[0] <= a < f[0] + f[1] for a in cost)]
if not found:
    sys.exit(f"no executed function's name ends with {wanted!r}")

for start, size, name in found:
    asm = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", "-M", "intel",
         f"--start-address={start:#x}", f"--stop-address={start + size:#x}", binary],
        capture_output=True, text=True, check=True).stdout
    hot = {}
    for line in asm.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(\S+)\s*(.*)", line)
        if m and cost.get(int(m.group(1), 16)):
            hot[int(m.group(1), 16)] = (m.group(2), m.group(3), cost[int(m.group(1), 16)])
    lines = subprocess.run(
        ["addr2line", "-a", "-i", "-C", "-e", binary] + [hex(a) for a in hot],
        capture_output=True, text=True, check=True).stdout
    frames, current = {}, None
    for line in lines.splitlines():
        if line.startswith("0x"):
            current = int(line, 16)
            frames[current] = []
        else:
            place = line.split(" (")[0]
            place = re.sub(r"^.*/crates/", "", place)
            if place.startswith("shoal") and not place.endswith(":?"):
                frames[current].append(place)

    kinds, ops = collections.Counter(), collections.Counter()
    outer, inner = collections.Counter(), collections.Counter()
    for a, (op, args, c) in hot.items():
        stack = "[rsp" in args or "[rbp" in args
        if op.startswith(("vmov", "vbroadcast")):
            kind = "moves to and from the stack" if stack else (
                "other memory moves" if "PTR" in args else "register moves")
        elif op.startswith(("vunpck", "vshuf", "vperm", "vinsert", "vextract", "vblendp")):
            kind = "shuffles (lanes gathered, scattered)"
        elif op.startswith("v") and (op.endswith("pd") or op.endswith("ps")):
            kind = "vector arithmetic"
        elif op.startswith("v") and (op.endswith("sd") or op.endswith("ss")):
            kind = "scalar arithmetic"
        else:
            kind = "integer and control"
        kinds[kind] += c
        ops[op] += c
        f = frames.get(a) or ["(no line)"]
        # from the function's own line inwards, through the calls inlined from its own file
        own_file = f[-1].rsplit(":", 1)[0]
        site = f[-1]
        for place in reversed(f[:-1]):
            if place.rsplit(":", 1)[0] != own_file:
                break
            site = place
        outer[site] += c
        inner[f[0]] += c
    total = sum(kinds.values())
    print(f"{name}: {total / steps:.0f} instructions per fleet step ({steps} steps)")
    for kind, c in kinds.most_common():
        print(f"  {c / steps:7.0f}  {100 * c / total:4.1f} %  {kind}")
    print("  mnemonics: " + ", ".join(f"{op} {c / steps:.0f}" for op, c in ops.most_common(12)))
    for title, table in (("by the call in its own file", outer),
                         ("by the line that did the work", inner)):
        print(f"  {title}:")
        for place, c in table.most_common(12):
            print(f"  {c / steps:7.0f}  {place}")
PY
