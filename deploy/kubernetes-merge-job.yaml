# The merge of the sweep that kubernetes-indexed-job.yaml runs: one pod that joins the shards'
# results on the koparka-results volume into results.csv (with results.json, the maps and
# index.md), byte for byte what one unsharded `koparka sweep` writes. Apply it only once every
# index of the shards' job has completed — it is a file of its own so that it is not applied with
# them:
#
#   kubectl wait --for=condition=complete job/koparka-sweep --timeout=2h
#   kubectl apply -f deploy/kubernetes-merge-job.yaml
#   kubectl wait --for=condition=complete job/koparka-sweep-merge --timeout=30m
#
# It fails, naming the missing runs and their shards, if a shard's results are not all there, and
# with exit status 3 if a run broke one of the sweep's expectations; neither is retried.
apiVersion: batch/v1
kind: Job
metadata:
  name: koparka-sweep-merge
  labels: { app: koparka, step: merge }
spec:
  backoffLimit: 0
  template:
    metadata:
      labels: { app: koparka, step: merge }
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: merge
          image: koparka:0.1.0
          imagePullPolicy: IfNotPresent
          # The shards ran here: the merge reads the sweep file by the path they recorded.
          workingDir: /koparka
          command: ["koparka", "sweep", "merge", "/results/case_a_workspace"]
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
