#!/usr/bin/env bash
# Runs examples/slurm/sweep.sbatch on a real Slurm scheduler and checks that the merged shards
# are the unsharded sweep byte for byte.
#
#     scripts/slurm-sweep-check.sh SHOAL_BINARY [TASKS]
#
# It sets up a one-node Slurm cluster on this host from Debian's packages (slurm-wlm, munge;
# installed when missing): munged with a fresh key, slurmctld and slurmd with a configuration
# of their own in a temporary directory (the host's /etc is not touched), ports chosen free.
# The plugins are the ones that work in a container without cgroups: proctrack/linuxproc,
# task/none, MpiDefault=none, no cgroup.conf. Then it submits the array job with `sbatch
# --wait` (TASKS tasks, default 4, one CPU each) on a small version of
# scenarios/paper-sweep.toml, merges the shards with `shoal sweep merge`, runs the same sweep
# unsharded and compares sweep.csv and sweep_summary.json with cmp. Every daemon is stopped on
# exit. Needs root, or sudo, for the daemons and the packages.
set -euo pipefail
cd "$(dirname "$0")/.."
root_dir="$(pwd)"
shoal="$(realpath "${1:?usage: scripts/slurm-sweep-check.sh SHOAL_BINARY [TASKS]}")"
tasks="${2:-4}"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo=sudo

if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
    echo "slurm: installing slurm-wlm and munge (Debian packages)"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
        slurm-wlm munge >/dev/null
fi

work="$(mktemp -d)"
chmod 755 "$work"
pids=()
cleanup() {
    local status=$?
    for pid in "${pids[@]}"; do $sudo kill "$pid" 2>/dev/null || true; done
    sleep 0.5
    for pid in "${pids[@]}"; do $sudo kill -9 "$pid" 2>/dev/null || true; done
    if [ "$status" -ne 0 ]; then
        for log in "$work"/*.log "$work"/job/slurm-*.out; do
            [ -f "$log" ] && { echo "--- $log"; tail -n 20 "$log"; }
        done
    fi
    $sudo rm -rf "$work"
    exit "$status"
}
trap cleanup EXIT

# a TCP port nobody listens on
free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# munge: a fresh key, its own socket
mkdir -p "$work/munge" && chmod 711 "$work/munge"
head -c 1024 /dev/urandom > "$work/munge/munge.key"
chmod 400 "$work/munge/munge.key"
$sudo munged --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/munged.log" \
    --seed-file="$work/munge/munged.seed" --force
for _ in $(seq 50); do [ -S "$work/munge/munge.socket" ] && break; sleep 0.1; done
pids+=("$(cat "$work/munge/munged.pid")")

node="$(hostname -s)"
cpus="$(nproc)"
mkdir -p "$work/state" "$work/spool" "$work/job"
cat > "$work/slurm.conf" <<EOF
ClusterName=shoal-check
SlurmctldHost=$node
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
NodeName=$node CPUs=$cpus State=UNKNOWN
PartitionName=check Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$work/slurm.conf"
$sudo slurmctld -f "$SLURM_CONF" -i
$sudo slurmd -f "$SLURM_CONF" -N "$node"
for _ in $(seq 100); do
    [ -s "$work/slurmctld.pid" ] && [ -s "$work/slurmd.pid" ] && break
    sleep 0.1
done
pids+=("$(cat "$work/slurmd.pid")" "$(cat "$work/slurmctld.pid")")
state=""
for _ in $(seq 100); do
    state="$(sinfo -h -n "$node" -o %t 2>/dev/null || true)"
    [ "$state" = "idle" ] && break
    sleep 0.2
done
if [ "$state" != "idle" ]; then
    echo "slurm: node $node is '${state:-unknown}', not idle, after 20 s" >&2
    exit 1
fi
echo "slurm: one-node cluster up ($node, $cpus CPUs, $(sinfo -V))"

# a small sweep: 24 runs of 20 s
sed -e 's/^runs = .*/runs = 24/' -e 's/^horizon = .*/horizon = 20.0/' \
    scenarios/paper-sweep.toml > "$work/job/sweep.toml"
grep -q '^runs = 24$' "$work/job/sweep.toml"
cd "$work/job"
started=$SECONDS
SHOAL="$shoal" SHOAL_SCENARIO=sweep.toml SHOAL_SHARDS=shards \
    sbatch --wait --quiet --array="1-$tasks" --cpus-per-task=1 \
    "$root_dir/examples/slurm/sweep.sbatch"
echo "slurm: the array of $tasks tasks finished in $((SECONDS - started)) s"
for i in $(seq "$tasks"); do
    [ -f "shards/$i/sweep.csv" ] || { echo "slurm: shard $i wrote no sweep.csv" >&2; exit 1; }
done
"$shoal" sweep merge --out merged shards/*
"$shoal" sweep sweep.toml --out whole --quiet
cmp merged/sweep.csv whole/sweep.csv
cmp merged/sweep_summary.json whole/sweep_summary.json
rows=$(($(wc -l < merged/sweep.csv) - 1))
if [ "$rows" -ne 24 ]; then
    echo "slurm: the merged sweep has $rows rows, not 24" >&2
    exit 1
fi
echo "slurm: $tasks shards merged = the unsharded sweep byte for byte ($rows runs)"
