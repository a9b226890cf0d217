#!/usr/bin/env bash
# The README's second command (and CI's): install what is missing, build, run every test: the
# ctest suite (unit, server, browser viewer, TLS proxy); every libFuzzer target under ASan +
# UBSan over its seed and regression corpus, then searching for HARDLINE_FUZZ_SECONDS (60) a
# target from a fixed seed; and the unit and server tests built with ASan + UBSan.
# scripts/test.sh --quick stops after the ctest suite.
# scripts/test.sh --sanitize address|thread only builds into build-asan (ASan + UBSan) or
# build-tsan (TSan), gcc -O1 -g1, and runs the unit and server tests there (ctest -LE web:
# not the browser viewer's, which test the page, not the C++).
set -euo pipefail
cd "$(dirname "$0")/.."

# sanitized_suite address|thread: the unit and server tests under that sanitizer.
sanitized_suite() {
  local san_dir san_flags
  if [ "$1" = address ]; then
    san_dir=build-asan
    # UBSan findings fail the test (they only print otherwise).
    san_flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
    # allocator_may_return_null: a size read from a hostile file (OpenVDB's blosc) fails as
    # bad_alloc, which the loaders turn into a refusal, as in a normal build.
    export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1:allocator_may_return_null=1}"
    export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
    export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/tests/sanitize/lsan.supp}"
  else
    san_dir=build-tsan
    san_flags="-fsanitize=thread -fno-omit-frame-pointer"
    export TSAN_OPTIONS="${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1}"
  fi
  if [ ! -f "$san_dir/build.ninja" ]; then
    # -O1 -g1: line tables for the reports at half the compile time of -O2 -g.
    cmake -S . -B "$san_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
      -DCMAKE_C_FLAGS="$san_flags" -DCMAKE_CXX_FLAGS="$san_flags" \
      -DCMAKE_EXE_LINKER_FLAGS="$san_flags" -DCMAKE_SHARED_LINKER_FLAGS="$san_flags"
  fi
  cmake --build "$san_dir" --target hardline hardline-tests hardline-server-tests -j "$(nproc)"
  ctest --test-dir "$san_dir" --output-on-failure -j "$(nproc)" -LE web
}

QUICK=
if [ $# -eq 1 ] && [ "$1" = --quick ]; then
  QUICK=1
elif [ $# -gt 0 ]; then
  if [ $# -ne 2 ] || [ "$1" != "--sanitize" ] || { [ "$2" != address ] && [ "$2" != thread ]; }; then
    echo "usage: scripts/test.sh [--quick | --sanitize address|thread]" >&2
    exit 2
  fi
  scripts/install-deps.sh
  sanitized_suite "$2"
  exit 0
fi
scripts/install-deps.sh --test
# playwright-core for the browser viewer's end-to-end test (tests/web; it drives /usr/bin/chromium
# and downloads no browser).
npm ci --prefix tests/web --no-audit --no-fund
scripts/build.sh
BUILD_DIR="${HARDLINE_BUILD_DIR:-build}"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc)"
[ -n "$QUICK" ] && exit 0
# Hostile input: every parser of network and scene-file bytes, first over its corpus (the
# regression inputs included), then searching for new inputs from a fixed seed (a find is
# replayed by its input, kept under build-fuzz/artifacts/, and becomes a regression input
# in tests/fuzz/corpus once fixed).
scripts/fuzz.sh all 0
scripts/fuzz.sh all "${HARDLINE_FUZZ_SECONDS:-60}" -seed=1
sanitized_suite address
