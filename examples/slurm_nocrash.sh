#!/usr/bin/env bash
# NoCrash for one driver as a Slurm array: 8 tasks, each one shard of the
# 2,700 episodes, all writing into the same results directory (a shared
# file system), each into its own episodes.shard-I-of-8.jsonl.
#
#   sbatch examples/slurm_nocrash.sh            # then, when all are done:
#   target/release/bench report results          # or any shard's tables
#
#SBATCH --job-name=samdrive-nocrash
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --time=02:00:00
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"
# --shard env reads SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT.
exec target/release/bench nocrash --driver "${DRIVER:-squeeze}" --shard env \
  --workers "${SLURM_CPUS_PER_TASK:-2}" --results "${RESULTS:-results}" --videos none
