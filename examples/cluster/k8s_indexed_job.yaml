# Retarget a whole manifest as a Kubernetes Indexed Job: each pod runs one shard; the pod's
# JOB_COMPLETION_INDEX is the shard and --shards must equal `completions` (an Indexed Job does
# not tell a pod how many completions there are). The manifest and the outputs live on a shared
# volume; every job writes its own folder atomically and a restarted pod skips complete jobs.
# Afterwards: bimanual batch --merge /data/out --out /data/out
apiVersion: batch/v1
kind: Job
metadata:
  name: bimanual-batch
spec:
  completions: 8
  parallelism: 8
  completionMode: Indexed
  backoffLimit: 16
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: bimanual
          image: bimanual:latest
          command: ["bimanual", "batch", "/data/manifest.csv", "--out", "/data/out", "--shards", "8", "--jobs", "2"]
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: bimanual-data
