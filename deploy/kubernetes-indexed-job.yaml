# The workspace sweep as a Kubernetes Indexed Job: 4 pods, each one shard of the runs
# (`--shard env` reads JOB_COMPLETION_INDEX; --shards is the job's completions), all writing
# results-<I>-of-4.csv/.json into one shared volume. When the job completes, the merge Job below
# joins them into results.csv, byte for byte what one unsharded `koparka sweep` writes, and draws
# the maps. A pod that is evicted or preempted gets SIGTERM: it stops cleanly, its finished runs
# kept in its journal, and the pod Kubernetes starts in its place for that index resumes there.
#
#   kubectl apply -f deploy/kubernetes-indexed-job.yaml
#   kubectl wait --for=condition=complete job/koparka-sweep --timeout=2h
#   kubectl apply -f deploy/kubernetes-indexed-job.yaml -l step=merge   (or uncomment it below)
#
# The image is the repository with a release build of koparka on its PATH (for example
# `FROM rust:1-bookworm`, `COPY . /koparka`, `RUN cargo install --path /koparka`, `WORKDIR /koparka`):
# the sweep names its scenes by paths from the sweep file, so the working folder is the checkout.
apiVersion: batch/v1
kind: Job
metadata:
  name: koparka-sweep
  labels: { app: koparka, step: shards }
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
          image: koparka:latest
          workingDir: /koparka
          command: ["koparka", "sweep", "sweeps/case_a_workspace.toml",
                    "--shard", "env", "--shards", "4", "--out", "/results/case_a_workspace", "--jobs", "2"]
          resources:
            requests: { cpu: "2", memory: 1Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: koparka-results }
---
# The merge: one pod, after every index has completed. Exit status 3 means an expectation broke.
apiVersion: batch/v1
kind: Job
metadata:
  name: koparka-sweep-merge
  labels: { app: koparka, step: merge }
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: koparka:latest
          workingDir: /koparka
          command: ["koparka", "sweep", "merge", "/results/case_a_workspace"]
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: koparka-results }
