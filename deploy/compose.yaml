# Local RobotSmith stack: Postgres, a one-off migration, and every role as its own service
# from one image. Run from deploy/: `docker compose up --build` (SIM_WORKERS=4 for 4 workers).
name: robotsmith

# What every RobotSmith service shares; each service below merges it and overrides the rest.
x-robotsmith: &robotsmith
  image: robotsmith:local
  build:
    context: ..
    dockerfile: deploy/Dockerfile
  restart: unless-stopped
  environment:
    <<: &common-env
      ROBOTSMITH_SERVICE_TOKEN: ${ROBOTSMITH_SERVICE_TOKEN:?set ROBOTSMITH_SERVICE_TOKEN (see deploy/.env.example)}
      ROBOTSMITH_LOG: ${ROBOTSMITH_LOG:-info}
    # Only the roles that use the store get its URL (designer, geometry, render do not).
    ROBOTSMITH_DATABASE_URL: postgres://robotsmith:${POSTGRES_PASSWORD:-robotsmith}@postgres:5432/robotsmith
  depends_on: &after-migrate
    migrate:
      condition: service_completed_successfully

services:
  postgres:
    image: postgres:16
    restart: unless-stopped
    environment:
      POSTGRES_DB: robotsmith
      POSTGRES_USER: robotsmith
      # A default for local use only; set POSTGRES_PASSWORD in .env for anything else.
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-robotsmith}
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U robotsmith -d robotsmith"]
      interval: 5s
      timeout: 5s
      retries: 20
      start_period: 10s
    volumes:
      - pgdata:/var/lib/postgresql/data

  # Applies the store's migrations once (idempotent; every serve applies them on connect too).
  migrate:
    <<: *robotsmith
    restart: "no"
    command: ["migrate"]
    depends_on:
      postgres:
        condition: service_healthy

  # REST API and dashboard on http://localhost:8080 (/healthz and /readyz need no token).
  api:
    <<: *robotsmith
    command:
      - serve
      - --services=api
      - --http=0.0.0.0:8080
      - --metrics=0.0.0.0:9464
      - --artifacts=/var/lib/robotsmith/artifacts
    ports:
      - "127.0.0.1:${ROBOTSMITH_HTTP_PORT:-8080}:8080"
    volumes:
      - artifacts:/var/lib/robotsmith/artifacts

  orchestrator:
    <<: *robotsmith
    command:
      - serve
      - --services=orchestrator
      - --grpc=0.0.0.0:50051
      - --metrics=0.0.0.0:9464
      - --designer-url=http://designer:50051
      - --geometry-url=http://geometry:50051
      - --render-url=http://render:50051
      - --artifacts=/var/lib/robotsmith/artifacts
    # On SIGTERM the orchestrator gives its job back to the queue.
    stop_grace_period: 60s
    volumes:
      - artifacts:/var/lib/robotsmith/artifacts
    depends_on:
      <<: *after-migrate
      designer:
        condition: service_started
      geometry:
        condition: service_started
      render:
        condition: service_started

  designer:
    <<: *robotsmith
    command: ["serve", "--services=designer", "--grpc=0.0.0.0:50051", "--metrics=0.0.0.0:9464"]
    environment:
      <<: *common-env
      # Empty: the offline designer. See the workspace README's Configuration section.
      ROBOTSMITH_MODEL_BASE_URL: ${ROBOTSMITH_MODEL_BASE_URL:-}
      ROBOTSMITH_MODEL: ${ROBOTSMITH_MODEL:-}
      ROBOTSMITH_MODEL_API_KEY: ${ROBOTSMITH_MODEL_API_KEY:-}
      MESHY_API_KEY: ${MESHY_API_KEY:-}

  geometry:
    <<: *robotsmith
    command: ["serve", "--services=geometry", "--grpc=0.0.0.0:50051", "--metrics=0.0.0.0:9464"]
    environment:
      <<: *common-env
      MESHY_API_KEY: ${MESHY_API_KEY:-}

  # Renders on lavapipe (CPU Vulkan) in a plain container.
  render:
    <<: *robotsmith
    command: ["serve", "--services=render", "--grpc=0.0.0.0:50051", "--metrics=0.0.0.0:9464"]
    environment: *common-env

  # The worker pool: `SIM_WORKERS=4 docker compose up` runs four. compose.gpu.yaml gives
  # them the host's NVIDIA GPUs.
  sim-worker:
    <<: *robotsmith
    command:
      - serve
      - --services=sim-worker
      - --workers=1
      - --grpc=0.0.0.0:50051
      - --metrics=0.0.0.0:9464
      - --drain-seconds=30
    # Workers finish or give back the rollout in hand within --drain-seconds of SIGTERM.
    stop_grace_period: 60s
    deploy:
      replicas: ${SIM_WORKERS:-2}

volumes:
  pgdata:
  artifacts:
