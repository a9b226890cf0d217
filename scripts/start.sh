#!/usr/bin/env bash
# The README's first command: install what is missing, build, and start the render server
# on the embedded default scene (builtin:default is always resident). Extra arguments go
# to `hardline serve` (default: --listen 127.0.0.1:8080).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
args=("$@")
if [ ${#args[@]} -eq 0 ]; then args=(--listen 127.0.0.1:8080); fi
echo "start: hardline serve ${args[*]} (viewer at http://<listen address>/, Ctrl-C to stop)"
exec build/bin/hardline serve "${args[@]}"
