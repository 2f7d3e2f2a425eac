#!/bin/bash
# A synthetic dataset as a SLURM job array: one array task per shard, every task writing into one
# folder on a shared file system. cutbench takes its shard from SLURM_ARRAY_TASK_ID,
# SLURM_ARRAY_TASK_COUNT and SLURM_ARRAY_TASK_MIN (any --array range, e.g. 0-15 or 1-16).
#
#   sbatch --array=0-15 deploy/slurm/generate.sbatch scenarios/full_grid.toml /shared/cutbench/full_grid
#   # when the array has finished (or as a dependent job: sbatch --dependency=afterany:JOBID ...):
#   cutbench verify /shared/cutbench/full_grid --shards 16
#
# `verify` lists the shards to rerun (`sbatch --array=3,7 ...` with the same script and arguments);
# a rerun simulates only the episodes that are missing or damaged. CUTBENCH names the binary
# (default: cutbench on PATH; build it with `cargo build --release --locked`).
#SBATCH --job-name=cutbench-generate
#SBATCH --cpus-per-task=4
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=cutbench-generate-%A_%a.out
set -euo pipefail
scenario=${1:?usage: sbatch --array=0-N generate.sbatch SCENARIO OUT}
out=${2:?usage: sbatch --array=0-N generate.sbatch SCENARIO OUT}
exec "${CUTBENCH:-cutbench}" generate --scenario "$scenario" --out "$out" --threads "${SLURM_CPUS_PER_TASK:-1}" --no-progress
