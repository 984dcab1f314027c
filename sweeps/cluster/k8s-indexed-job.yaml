# Kubernetes Indexed Job: one shard of a driftsweep sweep per completion index.
# Kubernetes sets JOB_COMPLETION_INDEX in every pod; `--shard-count` reads it.
# Results go to a shared volume (claim `driftsweep-results`); after the job completes, merge:
#   driftsweep merge /results/smoke/shard-*-of-3 --out /results/smoke
# Keep `completions`, `parallelism` and `--shard-count` equal. The image needs the driftsweep
# binary and the repository's sweeps/ folder (here under /work).
apiVersion: batch/v1
kind: Job
metadata:
  name: driftsweep-smoke
spec:
  completionMode: Indexed
  completions: 3
  parallelism: 3
  backoffLimit: 6
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: shard
          image: driftsweep:latest
          workingDir: /work
          command: ["/bin/sh", "-c"]
          args:
            - >-
              driftsweep sweep sweeps/smoke.toml --threads 2 --shard-count 3 --resume
              --out /results/smoke/shard-${JOB_COMPLETION_INDEX}-of-3
          resources:
            requests: {cpu: "2", memory: "1Gi"}
            limits: {memory: "2Gi"}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: driftsweep-results}
