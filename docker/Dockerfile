# hardline render server on Debian 12: a thin wrapper over the tested set-up scripts, so
# what CI tests (scripts/install-deps.sh, scripts/build.sh) is what this image runs.
FROM debian:12

RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends ca-certificates sudo && \
    rm -rf /var/lib/apt/lists/*

WORKDIR /opt/hardline
# The sources only (no build trees from a developer's checkout).
COPY CMakeLists.txt README.md /opt/hardline/
COPY kernels /opt/hardline/kernels
COPY protocol /opt/hardline/protocol
COPY server /opt/hardline/server
COPY client /opt/hardline/client
COPY bench /opt/hardline/bench
COPY tests /opt/hardline/tests
COPY scripts /opt/hardline/scripts
RUN scripts/install-deps.sh && scripts/build.sh && rm -rf /var/lib/apt/lists/*

# Run as an unprivileged user; scenes come from a volume, the token from a secret.
RUN useradd --system --home /var/lib/hardline --create-home hardline && mkdir -p /scenes && chown hardline /scenes
USER hardline
EXPOSE 8080
VOLUME ["/scenes"]
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=3 \
  CMD ["/opt/hardline/scripts/healthcheck.sh", "http://127.0.0.1:8080/healthz"]
ENTRYPOINT ["/opt/hardline/build/bin/hardline", "serve"]
CMD ["--listen", "0.0.0.0:8080", "--scenes", "/scenes", "--token-file", "/run/secrets/hardline_token"]
