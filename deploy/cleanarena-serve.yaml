# Many `cleanarena serve` replicas behind a headless Service: clients resolve every pod with
#   cleanarena tournament --remote dns:///cleanarena.<namespace>.svc.cluster.local:50051
# and gRPC's round_robin spreads new sessions over the pods; a session lives on one pod, and
# the client sends its later calls to that pod directly (README, "Serving"). Pod IPs must be
# reachable from the clients (they are inside the cluster).
# gRPC 1.51 carries unfixed HTTP/2 CVEs: keep this inside a trusted network. For TLS, mount a
# certificate whose names include the Service's DNS name and add
#   "--tls-cert", "/tls/tls.crt", "--tls-key", "/tls/tls.key"
# to args; clients then pass --tls-ca with the issuing CA.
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
