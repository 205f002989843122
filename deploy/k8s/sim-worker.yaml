# The simulation worker pool (role `sim-worker`) on GPU nodes: each pod claims rollout jobs
# from the queue in Postgres. KEDA (sim-worker-scaling.yaml) sets the replica count from the
# queue's depth, so no `replicas` here. On SIGTERM a worker waits up to --drain-seconds for
# the rollout in hand, then gives it back; the grace period covers that.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sim-worker
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: sim-worker
    app.kubernetes.io/part-of: robotsmith
spec:
  selector:
    matchLabels:
      app.kubernetes.io/name: robotsmith
      app.kubernetes.io/component: sim-worker
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 25%
      maxUnavailable: 25%
  template:
    metadata:
      labels:
        app.kubernetes.io/name: robotsmith
        app.kubernetes.io/component: sim-worker
        app.kubernetes.io/part-of: robotsmith
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      terminationGracePeriodSeconds: 60
      nodeSelector:
        nvidia.com/gpu.present: "true"
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: sim-worker
          image: robotsmith
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --services=sim-worker
            - --workers=1
            - --grpc=0.0.0.0:50051
            - --metrics=0.0.0.0:9464
            - --drain-seconds=30
          envFrom:
            - configMapRef:
                name: robotsmith
          env:
            - name: ROBOTSMITH_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: robotsmith
                  key: database-url
            - name: ROBOTSMITH_SERVICE_TOKEN
              valueFrom:
                secretKeyRef:
                  name: robotsmith
                  key: service-token
            # "graphics" makes the NVIDIA container toolkit mount the driver's Vulkan ICD;
            # without it wgpu falls back to lavapipe (CPU).
            - name: NVIDIA_DRIVER_CAPABILITIES
              value: compute,utility,graphics
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          readinessProbe:
            httpGet:
              path: /metrics
              port: metrics
            initialDelaySeconds: 2
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            httpGet:
              path: /metrics
              port: metrics
            initialDelaySeconds: 15
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 8Gi
              nvidia.com/gpu: 1
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 2Gi
