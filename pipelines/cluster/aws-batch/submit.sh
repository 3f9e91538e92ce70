#!/bin/sh
# Submits a pipeline to AWS Batch: an array job of its shards (job definition shards.json) and
# the merge (merge.json), which starts once every child has ended. Register both definitions
# first (their image, volume and pipeline file filled in), with the same shard count here:
#
#   aws batch register-job-definition --cli-input-json file://pipelines/cluster/aws-batch/shards.json
#   aws batch register-job-definition --cli-input-json file://pipelines/cluster/aws-batch/merge.json
#   pipelines/cluster/aws-batch/submit.sh QUEUE PIPELINE SHARDS
#
# Each child reads AWS_BATCH_JOB_ARRAY_INDEX and AWS_BATCH_JOB_ARRAY_SIZE (`--shard auto`).
# An array has 2 children at least: for one shard, submit one job with --shard 0/1.
set -eu
if [ $# -ne 3 ]; then
    echo "usage: $0 QUEUE PIPELINE SHARDS" >&2
    exit 2
fi
queue=$1 pipeline=$2 shards=$3
size=$("${MFEA_RL:-mfea-rl}" plan "$pipeline" --shards "$shards" --array-size)
array=$(aws batch submit-job --job-name mfea-rl-shards --job-queue "$queue" --job-definition mfea-rl-shard \
    --array-properties "size=$size" --query jobId --output text)
# SEQUENTIAL would chain the children; a plain dependency waits for the whole array.
merge=$(aws batch submit-job --job-name mfea-rl-merge --job-queue "$queue" --job-definition mfea-rl-merge \
    --depends-on "jobId=$array" --query jobId --output text)
echo "array job $array: $size shards of $pipeline; merge job $merge runs after them"
