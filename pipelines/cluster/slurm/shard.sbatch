#!/bin/sh
# One shard of a pipeline: a task of the array that submit.sh submits. The shard comes from
# SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT (`--shard auto`). A task that is cancelled,
# preempted or timed out stops after its current generation (Slurm sends SIGTERM first); run
# again (`scontrol requeue`, or --requeue on preemption) it resumes its runs exactly.
#SBATCH --job-name=mfea-rl-shard
#SBATCH --cpus-per-task=2
#SBATCH --requeue
#SBATCH --open-mode=append
set -eu
exec "${MFEA_RL:-mfea-rl}" pipeline "$MFEA_RL_PIPELINE" --out "$MFEA_RL_OUT" --shard auto --quiet
