# Non-secret settings every role reads from its environment.
apiVersion: v1
kind: ConfigMap
metadata:
  name: robotsmith
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/part-of: robotsmith
data:
  # tracing's env-filter syntax: info, debug, robotsmith=debug,info, ...
  ROBOTSMITH_LOG: info
  # Mesa's and NVIDIA's shader caches go to the /tmp emptyDir (the root fs is read-only).
  XDG_CACHE_HOME: /tmp/.cache
  # The model designer's endpoint and model (empty: the offline designer).
  ROBOTSMITH_MODEL_BASE_URL: ""
  ROBOTSMITH_MODEL: ""
