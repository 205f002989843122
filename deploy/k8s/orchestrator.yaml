# The orchestrator role (gRPC on 50051): claims jobs from the queue, calls the designer,
# geometry and render Services, queues rollouts for the sim workers, and writes artifacts
# to the shared PVC. On SIGTERM it gives its job back (it resumes from its checkpoint).
# With its ClusterIP Service.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: orchestrator
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: orchestrator
    app.kubernetes.io/part-of: robotsmith
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: robotsmith
      app.kubernetes.io/component: orchestrator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: robotsmith
        app.kubernetes.io/component: orchestrator
        app.kubernetes.io/part-of: robotsmith
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: orchestrator
          image: robotsmith
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --services=orchestrator
            - --grpc=0.0.0.0:50051
            - --metrics=0.0.0.0:9464
            - --designer-url=http://designer:50051
            - --geometry-url=http://geometry:50051
            - --render-url=http://render:50051
            - --artifacts=/var/lib/robotsmith/artifacts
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
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          readinessProbe:
            tcpSocket:
              port: grpc
            initialDelaySeconds: 2
            periodSeconds: 5
          livenessProbe:
            tcpSocket:
              port: grpc
            initialDelaySeconds: 10
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: "250m"
              memory: 512Mi
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
            - name: artifacts
              mountPath: /var/lib/robotsmith/artifacts
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
        - name: artifacts
          persistentVolumeClaim:
            claimName: artifacts
---
apiVersion: v1
kind: Service
metadata:
  name: orchestrator
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: orchestrator
    app.kubernetes.io/part-of: robotsmith
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: orchestrator
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
