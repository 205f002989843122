# TEMPLATE ONLY, not in kustomization.yaml: the Secret every role reads. The real values come
# from a secret manager (External Secrets, Sealed Secrets, Vault, or `kubectl create secret
# generic robotsmith --from-literal=...`); never commit them. Placeholders below.
apiVersion: v1
kind: Secret
metadata:
  name: robotsmith
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/part-of: robotsmith
type: Opaque
stringData:
  # The store, for the api, orchestrator, sim-worker, migrate Job and KEDA's scaler.
  database-url: postgres://robotsmith:CHANGE-ME@postgres.example.internal:5432/robotsmith?sslmode=require
  # Shared bearer token for the gRPC calls between roles (openssl rand -hex 32).
  service-token: CHANGE-ME
  # The model endpoint's key (ROBOTSMITH_MODEL_API_KEY) for the designer; may stay empty.
  model-api-key: ""
  # Meshy's key (MESHY_API_KEY) for mesh parts; may stay empty (offline shapes).
  meshy-api-key: ""
