# docker compose -f docker/compose.yaml up --build
# Put scene files into ./scenes and a bearer token into ./hardline_token (one line).
services:
  hardline:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "8080:8080"
    volumes:
      - ./scenes:/scenes:ro
    secrets:
      - hardline_token
    restart: unless-stopped
    stop_grace_period: 10s  # SIGTERM: frames in flight finish, sessions close cleanly
    healthcheck:
      test: ["CMD", "/opt/hardline/scripts/healthcheck.sh", "http://127.0.0.1:8080/healthz"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 30s

secrets:
  hardline_token:
    file: ./hardline_token
