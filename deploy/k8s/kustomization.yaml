# kustomize entry point: kubectl apply -k deploy/k8s (after creating the Secret `robotsmith`).
# secrets.example.yaml is deliberately not listed: applying it would overwrite real secrets.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: robotsmith
resources:
  - namespace.yaml
  - configmap.yaml
  - pvc.yaml
  - migrate-job.yaml
  - api.yaml
  - orchestrator.yaml
  - designer.yaml
  - geometry.yaml
  - render.yaml
  - sim-worker.yaml
  - sim-worker-scaling.yaml
# Point `robotsmith` at your registry: kustomize edit set image robotsmith=REGISTRY/robotsmith:TAG
images:
  - name: robotsmith
    newName: registry.example.com/robotsmith
    newTag: "0.0.0"
