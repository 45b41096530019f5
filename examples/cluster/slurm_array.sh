#!/bin/bash
# Retarget a whole manifest as a Slurm job array: each array task runs one shard of the
# manifest (job i of the manifest runs in shard i mod N); `bimanual batch` reads the shard from
# SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT (less SLURM_ARRAY_TASK_MIN). Outputs go to one
# shared folder: every job writes its own folder atomically, and a resubmitted task skips the
# jobs already complete. After the array, merge the shard summaries:
#
#   sbatch examples/cluster/slurm_array.sh manifest.csv /shared/out
#   sbatch --dependency=afterany:<array job id> --wrap "bimanual batch --merge /shared/out --out /shared/out"
#
#SBATCH --job-name=bimanual
#SBATCH --array=0-15
#SBATCH --cpus-per-task=4
#SBATCH --mem=2G
#SBATCH --time=02:00:00
set -euo pipefail
MANIFEST=${1:?usage: slurm_array.sh MANIFEST OUT}
OUT=${2:?usage: slurm_array.sh MANIFEST OUT}
bimanual batch "$MANIFEST" --out "$OUT" --jobs "${SLURM_CPUS_PER_TASK:-1}"
