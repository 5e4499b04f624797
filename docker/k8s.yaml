# scenepose on Kubernetes: two replicas of the server behind a headless Service, balanced by the
# gRPC client itself (one HTTP/2 connection per pod, calls round-robin over them).
#
#   docker build -f docker/Dockerfile -t REGISTRY/scenepose:0.1.0 . && docker push REGISTRY/scenepose:0.1.0
#   (edit the three `image:` lines below), then
#   kubectl apply -f docker/k8s.yaml
#   kubectl -n scenepose rollout status deployment/scenepose
#   kubectl -n scenepose logs job/scenepose-load        # the load report; served_by counts per bundle
#
# Why headless (clusterIP: None): a ClusterIP Service balances TCP connections, and a gRPC
# channel keeps one long-lived HTTP/2 connection, so every call of a client would go to the one
# pod that connection landed on. Without a cluster IP the Service's DNS name resolves to the
# ready pods' addresses; `scenepose-client --server dns:///scenepose.scenepose.svc.cluster.local:50051`
# (generally dns:///scenepose.<namespace>.svc.cluster.local:50051) connects to each and sends
# calls round-robin. Only pods whose readiness probe passes (bundle loaded: health SERVING) are
# in the answer. gRPC re-resolves the name when a connection drops, so pods that come later are
# used after a reconnect; for a fleet that scales often, put an L7 proxy in front instead
# (docker/nginx.conf, or a service mesh).
#
# Probes: the kubelet's own gRPC probe (Kubernetes >= 1.24 with the GRPCContainerProbe gate,
# GA in 1.27) calls grpc.health.v1.Health/Check on port 50051, the service the server
# implements: NOT_SERVING until the bundle is loaded, SERVING afterwards.
#
# Sizing: each pod runs 2 workers with 1 data-parallel thread each on 2 requested cores (the
# server's --threads-per-worker 0 would count the node's cores, not the pod's limit). The demo
# bundle peaks at about 230 MB resident with 2 requests in flight; a midlevel bundle needs more.
# Port 9464 is for the server's Prometheus metrics (--metrics-listen 0.0.0.0:9464, not enabled
# here).
#
# Another bundle than the baked-in demo: mount it at /models, e.g. from a PersistentVolumeClaim
# (volumes: [{name: models, persistentVolumeClaim: {claimName: scenepose-models, readOnly: true}}],
# volumeMounts: [{name: models, mountPath: /models, readOnly: true}]).
apiVersion: v1
kind: Namespace
metadata:
  name: scenepose
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: scenepose
  namespace: scenepose
  labels:
    app.kubernetes.io/name: scenepose
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: scenepose
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: scenepose
    spec:
      # SIGTERM drains in-flight calls for up to --drain-seconds (30 s); leave it time to.
      terminationGracePeriodSeconds: 40
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: scenepose
          image: scenepose:0.1.0  # REGISTRY/scenepose:0.1.0
          imagePullPolicy: IfNotPresent
          # The image's ENTRYPOINT is scenepose-server --models /models --listen 0.0.0.0:50051.
          # --request-memory-mb bounds one request's working memory (RESOURCE_EXHAUSTED beyond):
          # the memory limit below is sized from it, see resources.
          args: ["--workers", "2", "--threads-per-worker", "1", "--queue", "8", "--request-memory-mb", "768",
                 "--log-level", "info"]
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          startupProbe:  # loading a large bundle can take a while: up to 5 minutes
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          # Memory limit = workers x --request-memory-mb + the bundle and the process's own
          # (2 x 768 MiB + 512 MiB). Measured on this project's desk bundles with 2 workers and
          # bursts of 4 frames of the largest size --max-pixels lets in (1920 x 1080): peak RSS
          # 732 MB (baseline), 1398 MB (midlevel), 1496 MB (textured), from 357-456 MB loaded;
          # a burst of 8 PNGs claiming 4000 x 3000 pixels is refused and stays at 394 MB.
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
---
# Headless: DNS returns the ready pods' addresses, the client balances over them.
apiVersion: v1
kind: Service
metadata:
  name: scenepose
  namespace: scenepose
  labels:
    app.kubernetes.io/name: scenepose
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: scenepose
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
---
# A load run against the Service with client-side balancing (delete it and apply again to rerun):
# an init container writes a small synthetic dataset to an emptyDir, then scenepose-client load
# sends it round-robin to every ready pod. Its log ends with the report.
apiVersion: batch/v1
kind: Job
metadata:
  name: scenepose-load
  namespace: scenepose
spec:
  backoffLimit: 0
  ttlSecondsAfterFinished: 3600
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      volumes:
        - name: data
          emptyDir: {}
      initContainers:
        - name: dataset
          image: scenepose:0.1.0  # REGISTRY/scenepose:0.1.0
          command: ["/bin/sh", "-ec"]
          args:
            - >-
              scenepose-synth --log-level warn objects --set demo --out /data/objects &&
              scenepose-synth --log-level warn scenes --objects /data/objects --out /data/dataset
              --preset table --scenes 4 --frames 3 --seed 2026
          volumeMounts:
            - name: data
              mountPath: /data
      containers:
        - name: load
          image: scenepose:0.1.0  # REGISTRY/scenepose:0.1.0
          command: ["scenepose-client"]
          args: ["--server", "dns:///scenepose.scenepose.svc.cluster.local:50051", "--deadline-ms", "60000",
                 "load", "--dataset", "/data/dataset", "--concurrency", "4", "--duration", "30", "--warmup", "2"]
          volumeMounts:
            - name: data
              mountPath: /data
          resources:
            requests:
              cpu: 500m
              memory: 256Mi
