# Merge the shard results of eval-job.yaml into one results folder ($RESULTS/merged, the same
# report.md, metrics.json, run files and figures as one unsharded `ra-mpcc evaluate`). Start it
# when eval-job has completed (kubectl wait --for=condition=complete job/ra-mpcc-eval).
apiVersion: batch/v1
kind: Job
metadata:
  name: ra-mpcc-merge
  labels:
    app.kubernetes.io/name: ra-mpcc-merge
spec:
  completions: 1
  parallelism: 1
  backoffLimit: 2
  template:
    metadata:
      labels:
        app.kubernetes.io/name: ra-mpcc-merge
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: ra-mpcc:latest
          workingDir: /opt/ra-mpcc
          env:
            - name: SHARDS
              value: "8"
            - name: RESULTS
              value: /results/eval
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              # Every shard folder 1..N by name: a missing one is an error of merge, not a gap.
              dirs=""
              i=1
              while [ "$i" -le "$SHARDS" ]; do
                dirs="$dirs $RESULTS/shard-$i-of-$SHARDS"
                i=$((i + 1))
              done
              exec ra-mpcc merge --force --out "$RESULTS/merged" $dirs
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: ra-mpcc-results
