#!/usr/bin/env bash
# The physics engine alone: configures with -DLAPSPH_ENGINE_ONLY=ON, which finds only Eigen, threads,
# Bullet and GoogleTest, builds lapsph_engine and its tests in build-engine/ and runs them. It fails
# if the engine needs anything from build, organ, render or app, or a library behind them. Then the
# thread pool's tests and the engine's step tests again, under ThreadSanitizer.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
cmake -S . -B build-engine -G Ninja -DCMAKE_BUILD_TYPE=Release -DLAPSPH_ENGINE_ONLY=ON -DLAPSPH_BUILD_BENCH=OFF >/dev/null
cmake --build build-engine -j "$(nproc)"
ctest --test-dir build-engine -j "$(nproc)" --output-on-failure
# The engine's threaded code under ThreadSanitizer: the pool's lock-free job publication, and whole
# engine steps on two threads (small bodies: the elastic loops are checked bit for bit across thread
# counts by tests/test_determinism in the Release suite). In build-engine-tsan/
cmake -S . -B build-engine-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DLAPSPH_ENGINE_ONLY=ON -DLAPSPH_TSAN=ON -DLAPSPH_BUILD_BENCH=OFF >/dev/null
cmake --build build-engine-tsan -j "$(nproc)" --target test_thread_pool test_engine_step
export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1"
./build-engine-tsan/tests/test_thread_pool
./build-engine-tsan/tests/test_engine_step

