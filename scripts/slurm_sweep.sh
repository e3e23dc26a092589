#!/usr/bin/env bash
# A large sweep as a Slurm job array: each array task runs one interleaved shard of the grid
# (quadcpg sweep reads SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT and SLURM_ARRAY_TASK_MIN), and
# appends its trials to its own JSON-lines file; a task that is killed or preempted is resumed
# where it stopped when it runs again (--resume skips the trials already in its file).
# Afterwards, on any machine:
#
#   quadcpg merge sweep-part-*.jsonl --csv sweep.csv     # the CSV one machine would have written
#
# Submit with: sbatch --array=0-31 scripts/slurm_sweep.sh   (32 shards; any contiguous range)
#SBATCH --job-name=quadcpg-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --output=sweep-%A_%a.log
set -euo pipefail
QUADCPG=${QUADCPG:-quadcpg}
"$QUADCPG" sweep --gait walk,trot,pace,bound --omega1 8:40:0.01 --duration 30 --yes -q \
  --jobs "${SLURM_CPUS_PER_TASK:-4}" \
  --jsonl "sweep-part-${SLURM_ARRAY_TASK_ID}.jsonl" --resume
