#!/usr/bin/env bash
# Configures and builds lapsph. Usage: tools/build.sh [release|asan]  (default release)
#   release -> build/       Release
#   asan    -> build-asan/  RelWithDebInfo with AddressSanitizer + UndefinedBehaviorSanitizer, no benchmarks
set -euo pipefail
cd "$(dirname "$0")/.."
kind="${1:-release}"
case "$kind" in
  release) dir=build; flags=(-DCMAKE_BUILD_TYPE=Release) ;;
  # -g1: line tables for the sanitizers' stack traces, at a fraction of full debug information's build time
  asan) dir=build-asan; flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG" -DLAPSPH_SANITIZE=ON -DLAPSPH_BUILD_BENCH=OFF) ;;
  *) echo "usage: tools/build.sh [release|asan]" >&2; exit 2 ;;
esac
if [ ! -f "$dir/build.ninja" ]; then
  cmake -S . -B "$dir" -G Ninja "${flags[@]}" >/dev/null
fi
cmake --build "$dir" -j "$(nproc)"
