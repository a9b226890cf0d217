#!/usr/bin/env bash
# The README's first command: install what is missing, build, and run hardline on the
# embedded default scene. Extra arguments go to `hardline render`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
mkdir -p build/out
exec build/bin/hardline render --scene builtin:default --width 1024 --height 768 \
  --orbit 30,25,1.6 --out build/out/default.png --stats build/out/default.json "$@"
