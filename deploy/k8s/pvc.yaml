# Run artifacts, written by the orchestrator and served by the api: ReadWriteMany, so pods on
# different nodes share it (needs an RWX storage class: NFS, CephFS, EFS, Filestore, ...).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: artifacts
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/part-of: robotsmith
spec:
  accessModes:
    - ReadWriteMany
  # storageClassName: nfs-client  # uncomment and name your RWX class if it is not the default
  resources:
    requests:
      storage: 50Gi
