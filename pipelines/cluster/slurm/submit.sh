#!/bin/sh
# Submits a pipeline to Slurm: a job array with one task per shard, and a merge job that runs
# once every task has ended (afterany) and analyses the shared output folder.
#
#   pipelines/cluster/slurm/submit.sh PIPELINE SHARDS OUT [sbatch options for the shards...]
#
# OUT must be on a file system every node sees. The array size comes from `mfea-rl plan`, so a
# pipeline with fewer runs than SHARDS gets no idle tasks. The scheduler's own output goes to
# OUT/slurm/. Set MFEA_RL to the binary if `mfea-rl` is not on the nodes' PATH.
set -eu
if [ $# -lt 3 ]; then
    echo "usage: $0 PIPELINE SHARDS OUT [sbatch options...]" >&2
    exit 2
fi
pipeline=$1 shards=$2 out=$3
shift 3
here=$(cd "$(dirname "$0")" && pwd)
MFEA_RL=${MFEA_RL:-mfea-rl}
size=$("$MFEA_RL" plan "$pipeline" --shards "$shards" --out "$out" --array-size)
mkdir -p "$out/slurm"
export MFEA_RL MFEA_RL_PIPELINE="$pipeline" MFEA_RL_OUT="$out"
array=$(sbatch --parsable --array="0-$((size - 1))" --output="$out/slurm/shard-%A_%a.out" "$@" "$here/shard.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterany:$array" --output="$out/slurm/merge-%j.out" "$here/merge.sbatch")
merge=${merge%%;*}
echo "array job $array: $size shards of $pipeline into $out; merge job $merge runs after them"
echo "$array $merge" > "$out/slurm/jobs"
