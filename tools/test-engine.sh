#!/usr/bin/env bash
# The physics engine alone: configures with -DLAPSPH_ENGINE_ONLY=ON, which finds only Eigen, threads,
# Bullet and GoogleTest, builds lapsph_engine and its tests in build-engine/ and runs them. It fails
# if the engine needs anything from build, organ, render or app, or a library behind them.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
cmake -S . -B build-engine -G Ninja -DCMAKE_BUILD_TYPE=Release -DLAPSPH_ENGINE_ONLY=ON -DLAPSPH_BUILD_BENCH=OFF >/dev/null
cmake --build build-engine -j "$(nproc)"
ctest --test-dir build-engine -j "$(nproc)" --output-on-failure
