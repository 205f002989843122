# Applies the store's migrations (robotsmith migrate, idempotent; every serve applies them on
# connect too). A Job's pod template cannot change: delete the finished Job before applying a
# new image (kubectl -n robotsmith delete job migrate --ignore-not-found).
apiVersion: batch/v1
kind: Job
metadata:
  name: migrate
  namespace: robotsmith
  labels:
    app.kubernetes.io/name: robotsmith
    app.kubernetes.io/component: migrate
    app.kubernetes.io/part-of: robotsmith
spec:
  backoffLimit: 6
  activeDeadlineSeconds: 600
  template:
    metadata:
      labels:
        app.kubernetes.io/name: robotsmith
        app.kubernetes.io/component: migrate
        app.kubernetes.io/part-of: robotsmith
    spec:
      restartPolicy: OnFailure
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: migrate
          image: robotsmith
          imagePullPolicy: IfNotPresent
          args: ["migrate"]
          envFrom:
            - configMapRef:
                name: robotsmith
          env:
            - name: ROBOTSMITH_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: robotsmith
                  key: database-url
          resources:
            requests:
              cpu: 100m
              memory: 128Mi
            limits:
              memory: 512Mi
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
            sizeLimit: 256Mi
