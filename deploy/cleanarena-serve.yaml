# Many `cleanarena serve` replicas behind a headless Service: clients resolve every pod with
# dns:///cleanarena.<namespace>.svc.cluster.local:50051. NOTE: a session lives on one replica,
# so a client must keep each session's calls on the replica that created it (one channel per
# session with pick_first over the resolved addresses); see docs in README ("Serving").
# gRPC 1.51 carries unfixed HTTP/2 CVEs: keep this inside a trusted network.
apiVersion: v1
kind: Service
metadata:
  name: cleanarena
spec:
  clusterIP: None          # headless: DNS returns every pod
  selector:
    app: cleanarena
  ports:
    - name: grpc
      port: 50051
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: cleanarena
spec:
  replicas: 4
  selector:
    matchLabels:
      app: cleanarena
  template:
    metadata:
      labels:
        app: cleanarena
    spec:
      containers:
        - name: serve
          image: cleanarena:latest   # built from this repository on Debian 12 (scripts/dev build)
          args: ["serve", "--address", "0.0.0.0:50051", "--max-sessions", "64", "--idle-timeout-s", "300"]
          ports:
            - containerPort: 50051
          env:
            - name: CLEANARENA_TOKEN
              valueFrom:
                secretKeyRef: {name: cleanarena, key: token}
          readinessProbe:
            grpc: {port: 50051}     # the standard grpc.health.v1 service
          resources:
            requests: {cpu: "2", memory: 2Gi}
