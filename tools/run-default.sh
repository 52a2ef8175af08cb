#!/usr/bin/env bash
# README command (a): install, build, and run the shipped default scene into out/default/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh release
./build/lapsph run assets/scenes/default.json --out out/default "$@"
