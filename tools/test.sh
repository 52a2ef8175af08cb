#!/usr/bin/env bash
# README command (b): install, build, and run the whole test suite.
#   tools/test.sh          Release build in build/, every test (slow ones included)
#   tools/test.sh asan     the same suite under ASan + UBSan, in build-asan/, less the tests labelled slow
#                          and the long runs listed in asan_skip below
set -euo pipefail
cd "$(dirname "$0")/.."
kind="${1:-release}"
bash tools/install-deps.sh "$kind"
bash tools/build.sh "$kind"
if [ "$kind" = asan ]; then
  # Long runs of code that shorter tests already take through the sanitizers, 30-50x slower under
  # them (together about 20 of the sanitizer run's 40 core-minutes): bit-for-bit comparisons over
  # several thread counts, the substep sweep of the split integrator, and the golden images
  # (every scene rendered by llvmpipe), the free-camera replay and the output thread's pixels (llvmpipe
  # frames again), running every README example, the task stage's longer scene runs (its metrics,
  # scene format and one run of each goal kind stay), and the six uniaxial runs of the named laws (the
  # shipped uniaxial scene still runs once in Cli.EveryShippedSceneValidatesAndRuns, and the force
  # probes and tractions in the other Uniaxial tests). They run in the Release suite.
  asan_skip='^(Task\.(PressingTooHardFailsForTheForce|TouchingAForbiddenStructureFails|NeverReachingTheTargetFailsOnTheTimeLimitOrUnfinished|TheSessionWritesScoreJsonAndAReplayScoresTheSameBits)|Cli\.(GoldenImagesRenderHeadlessAndMatch|FreeCameraForReplayFromAnotherViewpoint|EveryReadmeExampleValidatesAndRuns)|Session\.RealtimeRendersOnTheOutputThreadTheSamePixels|Split\.InstrumentForceDoesNotDependOnTheSubsteps|Split\.DeterministicAcrossThreadsAndResumable|Determinism\.(ElasticHashesAgreeAcrossThreadCounts|SameThreadCountSameHash|HashesAgreeAcrossThreadCounts)|Uniaxial\.EachNamedLawFromTheCommandLineMatchesItsClosedForm)$'
  export ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1
  log=build-asan/asan-tests.log
  if ! ctest --test-dir build-asan --output-on-failure -j "$(nproc)" -LE slow -E "$asan_skip" --output-log "$log"; then
    # LeakSanitizer's own tracer sometimes crashes while it stops the threads at exit (llvmpipe's
    # among them): "Tracer caught signal 11 ... LeakSanitizer has encountered a fatal error", after
    # the test itself passed (google/sanitizers#1353). Only then are the failed tests run once more;
    # a test that really fails fails again.
    grep -q "LeakSanitizer has encountered a fatal error" "$log" || exit 1
    echo "test.sh: LeakSanitizer's tracer crashed in the run above; running the failed tests once more"
    ctest --test-dir build-asan --output-on-failure --rerun-failed
  fi
else
  ctest --test-dir build --output-on-failure -j "$(nproc)"
fi
