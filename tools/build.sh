#!/usr/bin/env bash
# Configures and builds lapsph. Usage: tools/build.sh [release|asan]  (default release)
#   release -> build/       Release
#   asan    -> build-asan/  RelWithDebInfo with AddressSanitizer + UndefinedBehaviorSanitizer, no benchmarks,
#                           built by clang with the fuzz harnesses linked to libFuzzer (tools/fuzz.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
kind="${1:-release}"
case "$kind" in
  release) dir=build; flags=(-DCMAKE_BUILD_TYPE=Release) ;;
  # -g1: line tables for the sanitizers' stack traces, at a fraction of full debug information's build time
  asan) dir=build-asan; flags=(-DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG"
                               -DLAPSPH_SANITIZE=ON -DLAPSPH_FUZZ=ON -DLAPSPH_BUILD_BENCH=OFF) ;;
  *) echo "usage: tools/build.sh [release|asan]" >&2; exit 2 ;;
esac
# a folder configured otherwise (an older build-asan made by g++) is configured afresh
if [ -f "$dir/CMakeCache.txt" ] && [ "$kind" = asan ] && ! grep -q "^LAPSPH_FUZZ:BOOL=ON" "$dir/CMakeCache.txt"; then
  rm -rf "$dir"
fi
if [ ! -f "$dir/build.ninja" ]; then
  cmake -S . -B "$dir" -G Ninja "${flags[@]}" >/dev/null
fi
cmake --build "$dir" -j "$(nproc)"
