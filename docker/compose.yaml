# docker compose -f docker/compose.yaml up --build
# Put scene files into ./scenes and a bearer token into ./hardline_token (one line).
services:
  hardline:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "8080:8080"
    # Uploads are stored in the scenes folder, so it is writable. Reaching the server by a
    # host name other than localhost needs that name in --public-host (a 403 otherwise):
    # command: ["--listen", "0.0.0.0:8080", "--scenes", "/scenes", "--token-file",
    #           "/run/secrets/hardline_token", "--public-host", "render.example.org"]
    volumes:
      - ./scenes:/scenes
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
