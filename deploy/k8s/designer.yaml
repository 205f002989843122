# The designer role (gRPC on 50051): proposes tool designs, offline or with the model
# endpoint named in the ConfigMap and the Secret's model-api-key. With its ClusterIP Service.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: designer
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: designer
    app.kubernetes.io/part-of: robotsmith
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: robotsmith
      app.kubernetes.io/component: designer
  template:
    metadata:
      labels:
        app.kubernetes.io/name: robotsmith
        app.kubernetes.io/component: designer
        app.kubernetes.io/part-of: robotsmith
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: designer
          image: robotsmith
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --services=designer
            - --grpc=0.0.0.0:50051
            - --metrics=0.0.0.0:9464
          envFrom:
            - configMapRef:
                name: robotsmith
          env:
            - name: ROBOTSMITH_SERVICE_TOKEN
              valueFrom:
                secretKeyRef:
                  name: robotsmith
                  key: service-token
            - name: ROBOTSMITH_MODEL_API_KEY
              valueFrom:
                secretKeyRef:
                  name: robotsmith
                  key: model-api-key
                  optional: true
            - name: MESHY_API_KEY
              valueFrom:
                secretKeyRef:
                  name: robotsmith
                  key: meshy-api-key
                  optional: true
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
              memory: 256Mi
            limits:
              memory: 1Gi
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
            sizeLimit: 1Gi
---
apiVersion: v1
kind: Service
metadata:
  name: designer
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: designer
    app.kubernetes.io/part-of: robotsmith
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: designer
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
