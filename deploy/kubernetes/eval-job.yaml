# Sharded evaluation as a Kubernetes Indexed Job: pod k (JOB_COMPLETION_INDEX = k, counted
# from 0) runs `ra-mpcc evaluate --shard (k+1)/N` (shards are counted from 1) and writes its
# shard result to the shared volume at $RESULTS/shard-<k+1>-of-<N>. Run merge-job.yaml after
# all N pods have completed. See deploy/README.md.
apiVersion: batch/v1
kind: Job
metadata:
  name: ra-mpcc-eval
  labels:
    app.kubernetes.io/name: ra-mpcc-eval
spec:
  completionMode: Indexed
  # N shards: completions, and SHARDS below, must be the same number.
  completions: 8
  parallelism: 8
  # A pod that dies (node lost, preempted) is retried; its shard starts over (--force).
  backoffLimit: 8
  template:
    metadata:
      labels:
        app.kubernetes.io/name: ra-mpcc-eval
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          # Built from the repository (deploy/README.md): the ra-mpcc binary on PATH and the
          # scenario suites in the working directory.
          image: ra-mpcc:latest
          workingDir: /opt/ra-mpcc
          env:
            - name: SHARDS
              value: "8"
            # One folder per evaluation on the shared volume.
            - name: RESULTS
              value: /results/eval
            # Further `evaluate` options (the same for every shard), e.g. "--runs 10 --cpu-slowdown 1,4".
            - name: EVAL_ARGS
              value: "--runs 10"
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              i=$((JOB_COMPLETION_INDEX + 1))
              # EVAL_ARGS is split on blanks on purpose (it is a list of options).
              exec ra-mpcc evaluate --shard "$i/$SHARDS" --force --out "$RESULTS/shard-$i-of-$SHARDS" $EVAL_ARGS
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: ra-mpcc-results
