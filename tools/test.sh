#!/usr/bin/env bash
# README command (b): install, build, and run the whole test suite.
#   tools/test.sh          Release build in build/
#   tools/test.sh asan     the same suite under ASan + UBSan, in build-asan/
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
bash tools/install-deps.sh
bash tools/build.sh "$preset"
ctest --preset "$preset" -j "$(nproc)"
