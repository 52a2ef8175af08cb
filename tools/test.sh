#!/usr/bin/env bash
# README command (b): install, build, and run the whole test suite.
#   tools/test.sh          Release build in build/, every test (slow ones included)
#   tools/test.sh asan     the same suite under ASan + UBSan, in build-asan/, less the tests labelled slow
set -euo pipefail
cd "$(dirname "$0")/.."
kind="${1:-release}"
bash tools/install-deps.sh
bash tools/build.sh "$kind"
if [ "$kind" = asan ]; then
  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --test-dir build-asan --output-on-failure -j "$(nproc)" -LE slow
else
  ctest --test-dir build --output-on-failure -j "$(nproc)"
fi
