#!/usr/bin/env bash
# Configures and builds lapsph. Usage: tools/build.sh [release|asan]  (default release)
#   release -> build/       asan -> build-asan/ (AddressSanitizer + UndefinedBehaviorSanitizer)
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
case "$preset" in release|asan) ;; *) echo "usage: tools/build.sh [release|asan]" >&2; exit 2 ;; esac
dir=build; [ "$preset" = asan ] && dir=build-asan
if [ ! -f "$dir/build.ninja" ]; then
  cmake --preset "$preset" >/dev/null
fi
cmake --build "$dir" -j "$(nproc)"
