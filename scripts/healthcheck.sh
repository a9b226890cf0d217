#!/usr/bin/env bash
# Exits 0 when GET URL answers 200 (used by docker/ as the container health check; needs
# only bash, no curl in the image). Usage: healthcheck.sh http://HOST:PORT/PATH
set -euo pipefail
url="${1:-http://127.0.0.1:8080/healthz}"
rest="${url#http://}"
hostport="${rest%%/*}"
path="/${rest#*/}"
host="${hostport%%:*}"
port="${hostport##*:}"
exec 3<>"/dev/tcp/${host}/${port}"
printf 'GET %s HTTP/1.1\r\nHost: %s\r\nConnection: close\r\n\r\n' "$path" "$hostport" >&3
read -r status_line <&3
case "$status_line" in
  "HTTP/1.1 200"*|"HTTP/1.0 200"*) exit 0 ;;
  *) echo "unhealthy: $status_line" >&2; exit 1 ;;
esac
