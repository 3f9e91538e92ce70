# The merge of the shards of shards.yaml: analyses the shared output folder once every run is
# done. Kubernetes has no dependency between Jobs: apply it after `kubectl wait` says the shards'
# Job is complete. While a run is missing it fails naming each one (and is not retried).
apiVersion: batch/v1
kind: Job
metadata:
  name: mfea-rl-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: ghcr.io/example/mfea-rl:latest
          command: ["mfea-rl", "pipeline", "pipelines/quickstart.toml", "--out", "/data/quickstart", "--merge"]
          resources:
            requests:
              cpu: "1"
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: mfea-rl-data
