# The namespace every RobotSmith object lives in.
apiVersion: v1
kind: Namespace
metadata:
  name: robotsmith
  labels:
    app.kubernetes.io/part-of: robotsmith
    # The pods run as non-root with no capabilities and RuntimeDefault seccomp.
    pod-security.kubernetes.io/enforce: restricted
