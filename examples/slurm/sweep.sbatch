#!/bin/bash
# A shoal Monte Carlo sweep as a Slurm array job: task I of N runs shard I/N of the sweep into
# shards/I; merge them once the array has finished (docs/sweeps.md):
#
#     sbatch examples/slurm/sweep.sbatch                      # 16 tasks of 8 CPUs each
#     sbatch --array=1-4 --cpus-per-task=2 examples/slurm/sweep.sbatch
#     shoal sweep merge --out sweep shards/*
#
# The environment chooses what runs: SHOAL (the shoal binary, default: shoal on PATH),
# SHOAL_SCENARIO (a scenario with a [sweep] section, default: scenarios/paper-sweep.toml) and
# SHOAL_SHARDS (where the shards go, default: shards), all relative to the directory sbatch was
# called from. The shard count is the array's size: --array=1-N on the command line overrides
# the line below.
#SBATCH --job-name=shoal-sweep
#SBATCH --array=1-16
#SBATCH --cpus-per-task=8
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
shoal="${SHOAL:-shoal}"
scenario="${SHOAL_SCENARIO:-scenarios/paper-sweep.toml}"
shards="${SHOAL_SHARDS:-shards}"
"$shoal" sweep "$scenario" --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --out "${shards}/${SLURM_ARRAY_TASK_ID}" --quiet
