# KEDA scales the sim-worker Deployment by the rollout queue's depth: one pod per 4 rollouts
# queued or leased, from 0 (an idle pool holds no GPU) to 32. Needs KEDA 2.x installed.
apiVersion: keda.sh/v1alpha1
kind: TriggerAuthentication
metadata:
  name: robotsmith-postgres
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: sim-worker
    app.kubernetes.io/part-of: robotsmith
spec:
  secretTargetRef:
    # The postgresql scaler takes a full connection string as `connection`.
    - parameter: connection
      name: robotsmith
      key: database-url
---
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: sim-worker
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: sim-worker
    app.kubernetes.io/part-of: robotsmith
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: sim-worker
  pollingInterval: 15
  # Seconds with an empty queue before the pool goes to zero.
  cooldownPeriod: 300
  minReplicaCount: 0
  maxReplicaCount: 32
  advanced:
    horizontalPodAutoscalerConfig:
      behavior:
        scaleDown:
          # Between 1 and 32 pods: shrink slowly, so a generation's gap between batches
          # of rollouts does not drop workers that the next batch needs.
          stabilizationWindowSeconds: 300
  triggers:
    - type: postgresql
      metadata:
        query: "SELECT count(*) FROM queue WHERE kind = 'rollout' AND state IN ('queued', 'leased')"
        targetQueryValue: "4"
        # Wake from zero as soon as one rollout waits.
        activationTargetQueryValue: "0"
      authenticationRef:
        name: robotsmith-postgres
