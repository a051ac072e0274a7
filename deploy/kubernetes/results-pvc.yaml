# The shared volume the shards write to and merge reads from: every pod of the Indexed Job
# mounts it at once, so it must be ReadWriteMany (NFS, CephFS, a cloud file store). Use your
# cluster's storage class.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: ra-mpcc-results
spec:
  accessModes:
    - ReadWriteMany
  resources:
    requests:
      storage: 20Gi
