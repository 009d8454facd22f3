# The image deploy/cleanarena-serve.yaml runs (cleanarena:latest): `cleanarena serve` on Debian 12,
# as a non-root user, its data directory installed beside it. Build: scripts/dev image (podman or
# docker). Rendering is Mesa's llvmpipe through EGL, as everywhere (no GPU needed).
FROM debian:12

# the packages scripts/setup installs (build and run time), then the build and its install into
# /opt/cleanarena: the binary and share/cleanarena (scenarios, robot files)
COPY . /src
RUN /src/scripts/setup \
 && cmake -S /src -B /tmp/build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCLEANARENA_BUILD_TESTS=OFF -DCLEANARENA_BUILD_BENCHMARKS=OFF \
 && cmake --build /tmp/build --target cleanarena \
 && cmake --install /tmp/build --prefix /opt/cleanarena \
 && rm -rf /tmp/build /src /root/.cache \
 && apt-get clean && rm -rf /var/lib/apt/lists/*

RUN useradd --system --uid 10001 --no-create-home --shell /usr/sbin/nologin cleanarena
ENV CLEANARENA_DATA_DIR=/opt/cleanarena/share/cleanarena
USER 10001
# gRPC (EnvService and grpc.health.v1, which the manifest's readiness probe asks)
EXPOSE 50051
ENTRYPOINT ["/opt/cleanarena/bin/cleanarena"]
CMD ["serve", "--address", "0.0.0.0:50051"]
