# A pipeline's shards as a Kubernetes Indexed Job: one pod per shard, all writing one shared
# volume. Kubernetes gives each pod JOB_COMPLETION_INDEX but no count, so the count is given
# twice here: `completions` and MFEA_RL_SHARDS must agree (`mfea-rl plan PIPELINE --shards N`
# prints the N to use). Replace the image (one with `mfea-rl` on its PATH and the pipeline files
# in its working folder) and the claim (ReadWriteMany: every pod mounts it).
#
#   kubectl apply -f pipelines/cluster/kubernetes/shards.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/mfea-rl-shards
#   kubectl apply -f pipelines/cluster/kubernetes/merge.yaml
#
# A pod that fails or is evicted is retried for its index (backoffLimitPerIndex, Kubernetes
# 1.29+) and resumes its runs; Kubernetes sends SIGTERM first, and the run stops after its
# current generation within the grace period.
apiVersion: batch/v1
kind: Job
metadata:
  name: mfea-rl-shards
spec:
  completionMode: Indexed
  completions: 3
  parallelism: 3
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 120
      containers:
        - name: shard
          image: ghcr.io/example/mfea-rl:latest
          command: ["mfea-rl", "pipeline", "pipelines/quickstart.toml", "--out", "/data/quickstart", "--shard", "auto", "--quiet"]
          env:
            - name: MFEA_RL_SHARDS
              value: "3"
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: mfea-rl-data
