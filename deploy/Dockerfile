# RobotSmith container image: one `robotsmith` binary that runs any role (serve --services ...).
# Build from the workspace root: docker build -f deploy/Dockerfile -t robotsmith:local .

# --- builder: the release binary -------------------------------------------------------
FROM rust:1.95-bookworm AS builder
WORKDIR /src
COPY . .
# The registry and target caches survive between builds (BuildKit); the binary is copied out
# of the cached target directory in the same step.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/usr/local/cargo/git \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p robotsmith \
    && install -m 0755 target/release/robotsmith /usr/local/bin/robotsmith

# --- runtime ---------------------------------------------------------------------------
FROM debian:bookworm-slim
# ca-certificates for TLS to model endpoints and hosted Postgres; libvulkan1 (the loader)
# and mesa-vulkan-drivers (lavapipe, a CPU Vulkan device) for wgpu where there is no GPU.
# On NVIDIA nodes the container toolkit mounts the driver's Vulkan ICD when
# NVIDIA_DRIVER_CAPABILITIES includes "graphics". Versions follow bookworm's point releases.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates libvulkan1 mesa-vulkan-drivers \
    && rm -rf /var/lib/apt/lists/*

RUN groupadd --system --gid 10001 robotsmith \
    && useradd --system --uid 10001 --gid 10001 --home-dir /var/lib/robotsmith \
        --no-create-home --shell /usr/sbin/nologin robotsmith \
    && install -d -o 10001 -g 10001 -m 0750 /var/lib/robotsmith /var/lib/robotsmith/artifacts

COPY --from=builder /usr/local/bin/robotsmith /usr/local/bin/robotsmith

# Caches (Mesa's and NVIDIA's shader caches) go to /tmp, so the root filesystem can be
# read-only; HOME is the data directory.
ENV HOME=/var/lib/robotsmith \
    XDG_CACHE_HOME=/tmp/.cache \
    ROBOTSMITH_LOG=info \
    NVIDIA_DRIVER_CAPABILITIES=compute,utility,graphics

USER 10001:10001
WORKDIR /var/lib/robotsmith
# 8080: REST API and dashboard (api); 50051: gRPC (the other roles); 9464: Prometheus.
EXPOSE 8080 50051 9464
ENTRYPOINT ["robotsmith"]
CMD ["serve"]
