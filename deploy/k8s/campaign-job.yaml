# An ATRS Dock campaign as a Kubernetes Indexed Job: one pod a shard, the shard index from the
# Job's completion index (JOB_COMPLETION_INDEX), every shard writing its document onto one
# shared volume. Set `completions` and SHARDS to the same N. README, "Running a campaign on a
# cluster", says how to apply it, wait for it and run the merge (merge-job.yaml).
apiVersion: v1
kind: ConfigMap
metadata:
  name: atrs-campaign
data:
  campaign.json: |
    {"name": "faults", "seed": 1, "trials_per_condition": 2000,
     "faults": ["none", "rf_loss", "dropped_frames", "frozen_frames", "silent_lift",
                "lying_lift_sensor"]}
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: atrs-results
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: atrs-campaign
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: atrs-dock:headless
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec atrs campaign run /campaign/campaign.json --calib /calib
              --shard "${JOB_COMPLETION_INDEX}/${SHARDS}" --out /results --threads 1
          env:
            - name: SHARDS
              value: "8"
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              memory: 1Gi
          volumeMounts:
            - name: campaign
              mountPath: /campaign
            - name: results
              mountPath: /results
      volumes:
        - name: campaign
          configMap:
            name: atrs-campaign
        - name: results
          persistentVolumeClaim:
            claimName: atrs-results
