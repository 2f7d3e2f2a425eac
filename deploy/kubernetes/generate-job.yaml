# A synthetic dataset as a Kubernetes Indexed Job: one pod per shard, every pod writing into one
# folder of a shared (ReadWriteMany) volume. cutbench takes its shard from JOB_COMPLETION_INDEX
# (set by Kubernetes in Indexed mode) and CUTBENCH_SHARD_COUNT (keep it equal to `completions`).
#
# The volume holds the cutbench binary and the repository's data folders (no image to build):
#   cargo build --release --locked
#   kubectl cp target/release/cutbench <pod-with-the-volume>:/data/cutbench/cutbench
#   kubectl cp robots specimens scenarios ... into /data/cutbench/
#   kubectl apply -f deploy/kubernetes/generate-job.yaml
#   kubectl wait --for=condition=complete job/cutbench-generate --timeout=4h
#   # then, in any pod with the volume:
#   /data/cutbench/cutbench verify /data/out/full_grid --shards 8
# `verify` lists the shards (indexes + 1) to rerun; a rerun of the Job simulates only the
# episodes that are missing or damaged.
apiVersion: batch/v1
kind: Job
metadata:
  name: cutbench-generate
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 16
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: generate
          image: debian:bookworm-slim
          command:
            - /data/cutbench/cutbench
            - generate
            - --scenario
            - /data/cutbench/scenarios/full_grid.toml
            - --out
            - /data/out/full_grid
            - --threads
            - "4"
            - --no-progress
          env:
            - name: CUTBENCH_SHARD_COUNT
              value: "8"
          resources:
            requests:
              cpu: "4"
              memory: 2Gi
            limits:
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: cutbench-data
