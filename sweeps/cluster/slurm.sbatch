#!/bin/bash
# Slurm array job: one shard of a driftsweep sweep per array task.
#
#   sbatch --array=0-(N-1) sweeps/cluster/slurm.sbatch SWEEP_FILE [RESULTS_DIR]
#
# Each task runs the units u with u mod N = SLURM_ARRAY_TASK_ID into
# RESULTS_DIR/shard-I-of-N (RESULTS_DIR defaults to results/<sweep file name>). A requeued or
# re-submitted task resumes its shard. When all tasks are done:
#
#   driftsweep merge RESULTS_DIR/shard-*-of-N --out RESULTS_DIR
#
# Set DRIFTSWEEP to the binary (default: driftsweep on PATH).
#SBATCH --job-name=driftsweep
#SBATCH --array=0-2
#SBATCH --cpus-per-task=1
#SBATCH --output=driftsweep-%A_%a.log
set -euo pipefail
SWEEP=${1:?usage: sbatch --array=0-(N-1) slurm.sbatch SWEEP_FILE [RESULTS_DIR]}
OUT=${2:-results/$(basename "$SWEEP" .toml)}
COUNT=${SLURM_ARRAY_TASK_COUNT:?not running as a Slurm array task}
INDEX=${SLURM_ARRAY_TASK_ID:?not running as a Slurm array task}
exec "${DRIFTSWEEP:-driftsweep}" sweep "$SWEEP" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --shard "$INDEX/$COUNT" \
    --out "$OUT/shard-$INDEX-of-$COUNT" \
    --resume
