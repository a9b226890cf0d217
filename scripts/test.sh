#!/usr/bin/env bash
# The README's second command (and CI's): install what is missing, build, run every test: the
# ctest suite (unit, server, browser viewer, TLS proxy), then every libFuzzer target over its
# seed and regression corpus under ASan + UBSan (scripts/fuzz.sh all 0: deterministic; a
# search for new finds is scripts/fuzz.sh all SECONDS, or HARDLINE_FUZZ_SECONDS here).
# scripts/test.sh --quick stops after the ctest suite.
# scripts/test.sh --sanitize address|thread builds into build-asan (ASan + UBSan) or
# build-tsan (TSan), gcc -O1 -g1, and runs the unit and server tests there (ctest -LE web:
# not the browser viewer's, which test the page, not the C++).
set -euo pipefail
cd "$(dirname "$0")/.."
QUICK=
if [ $# -eq 1 ] && [ "$1" = --quick ]; then
  QUICK=1
elif [ $# -gt 0 ]; then
  if [ $# -ne 2 ] || [ "$1" != "--sanitize" ] || { [ "$2" != address ] && [ "$2" != thread ]; }; then
    echo "usage: scripts/test.sh [--quick | --sanitize address|thread]" >&2
    exit 2
  fi
  scripts/install-deps.sh
  if [ "$2" = address ]; then
    SAN_DIR=build-asan
    # UBSan findings fail the test (they only print otherwise).
    SAN_FLAGS="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
    # allocator_may_return_null: a size read from a hostile file (OpenVDB's blosc) fails as
    # bad_alloc, which the loaders turn into a refusal, as in a normal build.
    export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1:allocator_may_return_null=1}"
    export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
    export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/tests/sanitize/lsan.supp}"
  else
    SAN_DIR=build-tsan
    SAN_FLAGS="-fsanitize=thread -fno-omit-frame-pointer"
    export TSAN_OPTIONS="${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1}"
  fi
  if [ ! -f "$SAN_DIR/build.ninja" ]; then
    # -O1 -g1: line tables for the reports at half the compile time of -O2 -g.
    cmake -S . -B "$SAN_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
      -DCMAKE_C_FLAGS="$SAN_FLAGS" -DCMAKE_CXX_FLAGS="$SAN_FLAGS" \
      -DCMAKE_EXE_LINKER_FLAGS="$SAN_FLAGS" -DCMAKE_SHARED_LINKER_FLAGS="$SAN_FLAGS"
  fi
  cmake --build "$SAN_DIR" --target hardline hardline-tests hardline-server-tests -j "$(nproc)"
  exec ctest --test-dir "$SAN_DIR" --output-on-failure -j "$(nproc)" -LE web
fi
scripts/install-deps.sh --test
# playwright-core for the browser viewer's end-to-end test (tests/web; it drives /usr/bin/chromium
# and downloads no browser).
npm ci --prefix tests/web --no-audit --no-fund
scripts/build.sh
BUILD_DIR="${HARDLINE_BUILD_DIR:-build}"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc)"
[ -n "$QUICK" ] && exit 0
# Hostile input: every parser of network and scene-file bytes over its corpus under ASan +
# UBSan. Tests are deterministic: a timed search finds new inputs at random (two in one CI
# run of 60 s a target), so it is run apart. (The whole suite under ASan, scripts/test.sh
# --sanitize address, builds for 20-40 min on two cores: run apart too.)
exec scripts/fuzz.sh all "${HARDLINE_FUZZ_SECONDS:-0}"
