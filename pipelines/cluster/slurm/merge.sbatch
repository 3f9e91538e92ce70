#!/bin/sh
# The merge: analyses the shared output folder once every run of the pipeline is done. While a
# run is missing it fails naming each one; requeue their tasks, then submit this again:
#   MFEA_RL_PIPELINE=... MFEA_RL_OUT=... sbatch pipelines/cluster/slurm/merge.sbatch
#SBATCH --job-name=mfea-rl-merge
#SBATCH --cpus-per-task=1
set -eu
exec "${MFEA_RL:-mfea-rl}" pipeline "$MFEA_RL_PIPELINE" --out "$MFEA_RL_OUT" --merge
