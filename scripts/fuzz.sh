#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz) into build-fuzz (clang-14, ASan + UBSan; configured
# once) and runs TARGET for SECONDS on a scratch copy of its seed corpus (tests/fuzz/corpus/
# TARGET, never written to), or each target in turn with "all". Exits non-zero on a crash,
# a leak, a timeout or running out of memory; the input that did it is kept under
# build-fuzz/artifacts/TARGET/. Options after SECONDS go to libFuzzer as they are.
#   scripts/fuzz.sh client_message 60
#   scripts/fuzz.sh all 90
#   scripts/fuzz.sh ply 0 build-fuzz/artifacts/ply/crash-...   (SECONDS 0: run those inputs once)
set -euo pipefail
cd "$(dirname "$0")/.."

TARGETS=(client_message server_message frame_header transfer_function ply obj off stl glb gltf vdb)
usage() {
  echo "usage: scripts/fuzz.sh TARGET|all SECONDS [libFuzzer options or inputs...]" >&2
  echo "targets: ${TARGETS[*]}" >&2
  exit 2
}
[ $# -ge 2 ] || usage
TARGET="$1"
SECONDS_EACH="$2"
shift 2
[[ "$SECONDS_EACH" =~ ^[0-9]+$ ]] || usage
if [ "$TARGET" != all ] && [[ ! " ${TARGETS[*]} " =~ " $TARGET " ]]; then
  echo "fuzz: unknown target '$TARGET'" >&2
  usage
fi

BUILD_DIR="${HARDLINE_FUZZ_BUILD_DIR:-build-fuzz}"
scripts/install-deps.sh --fuzz
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  # -O1 with assertions on: the usual fuzzing trade of speed for checks.
  cmake -S . -B "$BUILD_DIR" -G Ninja -DHARDLINE_FUZZ=ON \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCMAKE_BUILD_TYPE=Debug -DCMAKE_C_FLAGS_DEBUG="-O1 -g" -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g"
fi
cmake --build "$BUILD_DIR" --target hardline-fuzz -j "$(nproc)"

# A crash aborts at once (UBSan is set to abort at build time); leaks count as crashes.
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:allocator_may_return_null=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

# run_one TARGET: 0 when the run found nothing.
run_one() {
  local t="$1" seeds="tests/fuzz/corpus/$1" work="$BUILD_DIR/corpus/$1" artifacts="$BUILD_DIR/artifacts/$1/"
  local log="$BUILD_DIR/logs/$1.log"
  mkdir -p "$work" "$artifacts" "$(dirname "$log")"
  # The working corpus keeps what earlier runs found; the seeds are copied in each time.
  # HARDLINE_FUZZ_SKIP_REGRESS=1 leaves out the regress-* inputs (crashes found and not fixed
  # yet stop a run at its first pass over the corpus).
  if [ -d "$seeds" ]; then
    for f in "$seeds"/*; do
      case "$(basename "$f")" in regress-*) [ -n "${HARDLINE_FUZZ_SKIP_REGRESS:-}" ] && continue ;; esac
      cp -n "$f" "$work"/ 2>/dev/null || true
    done
  fi
  local inputs=("$work")
  local extra=()
  if [ "$SECONDS_EACH" -eq 0 ]; then  # run the given inputs (or the corpus) once, no fuzzing
    extra=(-runs=0)
    if [ $# -gt 1 ]; then inputs=(); fi
  else
    extra=(-max_total_time="$SECONDS_EACH")
  fi
  shift
  local rc=0
  # vdb: the server runs load_vdb in hardline-vdb-reader, a process of its own whose address
  # space is capped, so an allocation past the cap fails there (std::bad_alloc: the file is
  # refused), and OpenVDB's leaks of a tree it gives up on end with the process. The harness
  # fails allocations past 3 GiB the same way (its own operator new: ASan's reports them as a
  # fatal out-of-memory), fork mode goes on past an out-of-memory by RSS, and
  # tests/fuzz/vdb.lsan.supp names those reads.
  local target_env=()
  if [ "$t" = vdb ]; then
    target_env=(LSAN_OPTIONS="suppressions=$PWD/tests/fuzz/vdb.lsan.supp")
    if [ "$SECONDS_EACH" -gt 0 ]; then extra+=(-fork=1 -ignore_ooms=1); fi
  fi
  env "${target_env[@]}" "$BUILD_DIR/bin/fuzz_$t" "${extra[@]}" -rss_limit_mb=4096 -timeout="${HARDLINE_FUZZ_TIMEOUT:-30}" \
    -print_final_stats=1 -artifact_prefix="$artifacts" "$@" "${inputs[@]}" >"$log" 2>&1 || rc=$?
  local execs speed
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  speed=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  if [ -z "$execs" ]; then  # fork mode (vdb): the last "#N: cov: ... exec/s S" line
    execs=$(sed -n 's/^#\([0-9]*\): cov:.*/\1/p' "$log" | tail -1)
    speed=$(sed -n 's/^#[0-9]*: cov:.*exec\/s \([0-9]*\).*/\1/p' "$log" | tail -1)
  fi
  if [ "$rc" -ne 0 ]; then
    tail -n 80 "$log" >&2
    echo "fuzz $t: FAILED (exit $rc) after ${execs:-?} executions; log $log, input in $artifacts" >&2
    return 1
  fi
  echo "fuzz $t: ${execs:-?} executions (${speed:-?}/s), corpus $(ls "$work" | wc -l) files; log $log"
}

if [ "$TARGET" = all ]; then
  failed=()
  for t in "${TARGETS[@]}"; do run_one "$t" "$@" || failed+=("$t"); done
  if [ ${#failed[@]} -ne 0 ]; then
    echo "fuzz: ${#failed[@]} of ${#TARGETS[@]} targets failed: ${failed[*]}" >&2
    exit 1
  fi
  echo "fuzz: all ${#TARGETS[@]} targets ran clean for ${SECONDS_EACH} s each"
else
  run_one "$TARGET" "$@"
fi
