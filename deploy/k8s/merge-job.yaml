# The merge after the campaign's Indexed Job (campaign-job.yaml) has completed:
#   kubectl wait --for=condition=complete job/atrs-campaign --timeout=24h
#   kubectl apply -f deploy/k8s/merge-job.yaml
# It writes /results/report/ (report.md, report.json, the figures) and prints the table to its log.
apiVersion: batch/v1
kind: Job
metadata:
  name: atrs-campaign-report
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: report
          image: atrs-dock:headless
          args: ["campaign", "report", "/results"]
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: atrs-results
