# The geometry role (gRPC on 50051): builds designs into meshes (Meshy for mesh parts when
# the Secret's meshy-api-key is set). With its ClusterIP Service.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: geometry
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: geometry
    app.kubernetes.io/part-of: robotsmith
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: robotsmith
      app.kubernetes.io/component: geometry
  template:
    metadata:
      labels:
        app.kubernetes.io/name: robotsmith
        app.kubernetes.io/component: geometry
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
        - name: geometry
          image: robotsmith
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --services=geometry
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
              cpu: "500m"
              memory: 512Mi
            limits:
              memory: 4Gi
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
  name: geometry
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: geometry
    app.kubernetes.io/part-of: robotsmith
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: geometry
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
