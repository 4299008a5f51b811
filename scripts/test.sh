#!/usr/bin/env bash
# Sets up a fresh machine (Debian packages), builds everything in Release and runs the tests.
# Usage: bash scripts/test.sh [--sanitize] [extra ctest args]
#   --sanitize: the whole suite built with AddressSanitizer + UndefinedBehaviorSanitizer
#               (-DBIPO_SANITIZE=ON, RelWithDebInfo, in build-sanitize/; no Python module, whose
#               interpreter does not load ASan). Any finding fails its test. This build and run
#               take far longer than CI's budget allows next to the normal run, so .ci/run does
#               not use it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if [ "${1:-}" = --sanitize ]; then
  shift
  # -O1 -g1: about half the compile time of RelWithDebInfo's -O2 -g, with file:line in reports.
  cmake -S . -B build-sanitize -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBIPO_SANITIZE=ON \
    -DBIPO_BUILD_BENCH=OFF -DBIPO_BUILD_PYTHON=OFF \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG"
  cmake --build build-sanitize -j"$(nproc)"
  # LibTorch's one-time allocations at exit are not ours: leaks are not reported.
  export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:strict_string_checks=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  ctest --test-dir build-sanitize --output-on-failure -j"$(nproc)" "$@"
  # Any report aborts its tool; also look for one in the output of the tests that passed.
  if grep -lE "ERROR: (Address|Leak)Sanitizer|runtime error:" build-sanitize/Testing/Temporary/LastTest.log; then
    echo "sanitizer reports in build-sanitize/Testing/Temporary/LastTest.log"
    exit 1
  fi
  exit
fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DBIPO_BUILD_BENCH=OFF
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure -j"$(nproc)" "$@"
