# The workspace sweep as a Kubernetes Indexed Job: 4 pods, each one shard of the runs
# (`--shard env` reads JOB_COMPLETION_INDEX; --shards is the job's completions), all writing
# results-<I>-of-4.csv/.json into one shared volume, the claim below. When the job is complete, the
# merge Job (kubernetes-merge-job.yaml, its own file, applied only then) joins them into
# results.csv, byte for byte what one unsharded `koparka sweep` writes, and draws the maps:
#
#   kubectl apply -f deploy/kubernetes-indexed-job.yaml      # the claim and the shards
#   kubectl wait --for=condition=complete job/koparka-sweep --timeout=2h
#   kubectl apply -f deploy/kubernetes-merge-job.yaml
#   kubectl wait --for=condition=complete job/koparka-sweep-merge --timeout=30m
#
# The image is built from the repository by its Containerfile (see deploy/README.md):
# `podman build -f Containerfile -t koparka:0.1.0 .`, then pushed to a registry the cluster pulls
# from (retag it there and name that as `image:` here and in the merge's file) or loaded into the
# nodes (`kind load docker-image koparka:0.1.0`, `minikube image load koparka:0.1.0`). Its working folder /koparka
# holds scenes/ and sweeps/: the sweep names its scenes by paths from the sweep file.
#
# A pod that is evicted or preempted gets SIGTERM: koparka lets the runs under way end (the grace
# period below gives them time), keeps its finished runs in its journal on the volume, and the pod
# Kubernetes starts in its place for that index resumes there; such a disruption does not count
# against the index's retries (podFailurePolicy).
#
# The results' volume: every shard pod writes into it at once, from whatever node it runs on, and
# the merge reads it afterwards, so it must be ReadWriteMany (NFS, CephFS, a cloud file store;
# name its storageClassName if the cluster's default class cannot do RWX). It outlives the jobs:
# `kubectl delete job koparka-sweep koparka-sweep-merge` keeps the results.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: koparka-results
  labels: { app: koparka }
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests: { storage: 1Gi }
---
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
  podFailurePolicy:
    rules:
      # Evicted, preempted, its node drained: not the shard's fault; the new pod resumes.
      - action: Ignore
        onPodConditions:
          - { type: DisruptionTarget, status: "True" }
  template:
    metadata:
      labels: { app: koparka, step: shards }
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 120
      securityContext:
        # The image's own user; fsGroup makes the volume writable by it.
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: sweep
          image: koparka:0.1.0
          imagePullPolicy: IfNotPresent
          workingDir: /koparka
          # sh, not koparka, is the container's first process, the one the pod's SIGTERM reaches:
          # it passes the signal on, so that koparka stops cleanly (runs under way end, finished
          # ones kept in the journal) before the grace period's SIGKILL.
          command: ["/bin/sh", "-c"]
          args:
            - |
              koparka sweep sweeps/case_a_workspace.toml --shard env --shards 4 \
                --out /results/case_a_workspace --jobs 1 &
              pid=$!
              trap 'kill -TERM "$pid"' TERM INT
              wait "$pid"; status=$?
              # A trapped signal ends `wait` early: wait on until koparka itself has exited.
              while kill -0 "$pid" 2> /dev/null; do wait "$pid"; status=$?; done
              # 3: a run broke one of the sweep's expectations; the shard has written its results
              # all the same, so it is done (not retried), and the merge reports the broken runs.
              if [ "$status" -eq 3 ]; then exit 0; fi
              exit "$status"
          # One CPU per shard (--jobs 1), so a shard fits a 2-CPU node beside the system's pods.
          resources:
            requests: { cpu: "1", memory: 512Mi }
            limits: { memory: 1Gi }
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: { drop: [ALL] }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: koparka-results }
