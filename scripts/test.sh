#!/usr/bin/env bash
# The README's second command (and CI's): install what is missing, build, run every test.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --test
# playwright-core for the browser viewer's end-to-end test (tests/web; it drives /usr/bin/chromium
# and downloads no browser).
npm ci --prefix tests/web --no-audit --no-fund
scripts/build.sh
BUILD_DIR="${HARDLINE_BUILD_DIR:-build}"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc)"
