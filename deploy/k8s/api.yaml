# The REST API and dashboard (role `api`) on 8080, with its ClusterIP Service. /healthz and
# /readyz need no token; everything else needs an API token (robotsmith token create).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: api
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: api
    app.kubernetes.io/part-of: robotsmith
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: robotsmith
      app.kubernetes.io/component: api
  template:
    metadata:
      labels:
        app.kubernetes.io/name: robotsmith
        app.kubernetes.io/component: api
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
        - name: api
          image: robotsmith
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --services=api
            - --http=0.0.0.0:8080
            - --metrics=0.0.0.0:9464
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
            - name: http
              containerPort: 8080
            - name: metrics
              containerPort: 9464
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 3
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 100m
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
  name: api
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: api
    app.kubernetes.io/part-of: robotsmith
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: api
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
