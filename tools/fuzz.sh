#!/usr/bin/env bash
# Runs the fuzz harnesses of tests/fuzz (libFuzzer, ASan + UBSan) for a fixed time each and reports
# what they executed and found. Usage: tools/fuzz.sh [SECONDS] [HARNESS...]
#   tools/fuzz.sh 20        what CI runs: 20 s each
#   tools/fuzz.sh 3600      the long run (an hour each); harness names: scene volume dicom mesh model_file recording
# New inputs are kept in build-asan/fuzz/corpus/HARNESS (reused by the next run); an input that
# crashes, leaks or hangs (20 s) is written to build-asan/fuzz/found/ and the script exits 1.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-20}"
shift || true
harnesses=("$@")
[ ${#harnesses[@]} -eq 0 ] && harnesses=(scene volume dicom mesh model_file recording)
bash tools/install-deps.sh asan
bash tools/build.sh asan >/dev/null
declare -A seeds=([scene]=assets/scenes [dicom]=tests/data/totalseg-ct-dicom/slices)
declare -A max_len=([dicom]=262144)
mkdir -p build-asan/fuzz/found
failed=0
printf '%-12s %10s %8s %8s  %s\n' harness executions per_s corpus result
for h in "${harnesses[@]}"; do
  exe=build-asan/tests/fuzz/fuzz_$h
  [ -x "$exe" ] || { echo "tools/fuzz.sh: no harness $h (expected $exe)" >&2; exit 2; }
  corpus=build-asan/fuzz/corpus/$h
  mkdir -p "$corpus"
  log=build-asan/fuzz/$h.log
  before=$(find build-asan/fuzz/found -maxdepth 1 -name "$h-*" | wc -l)
  set +e
  # decoders in their own process (src/organ/isolate.cpp) get 2 s, so an input that makes one loop is
  # refused quickly; the fuzzer's own limit for an input, 20 s, is for hangs in lapsph itself
  LAPSPH_DECODE_TIMEOUT=2 ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 "$exe" -seed=1 -max_total_time="$seconds" -timeout=20 \
    -rss_limit_mb=4096 -max_len="${max_len[$h]:-65536}" -print_final_stats=1 -artifact_prefix="build-asan/fuzz/found/$h-" \
    "$corpus" ${seeds[$h]:-} $( [ -d "tests/fuzz/corpus/$h" ] && echo "tests/fuzz/corpus/$h" ) >"$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo 0)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo 0)
  size=$(find "$corpus" -type f | wc -l)
  # a decoder's child process (src/organ/isolate.cpp) that dies of libFuzzer's malloc limit writes its
  # input to found/ while the harness goes on: lapsph survived it, but the file cost the child more
  # memory than any input may
  after=$(find build-asan/fuzz/found -maxdepth 1 -name "$h-*" | wc -l)
  if [ $rc -ne 0 ]; then result="FOUND (exit $rc): see $log"; failed=1
  elif [ "$after" -gt "$before" ]; then result="FOUND ($((after - before)) in a decoder's child, build-asan/fuzz/found/$h-*)"; failed=1
  else result=clean; fi
  printf '%-12s %10s %8s %8s  %s\n' "$h" "${runs:-0}" "${rate:-0}" "$size" "$result"
  [ $rc -eq 0 ] || grep -m1 -A12 "ERROR: \|==ERROR\|runtime error\|deadly signal\|timeout" "$log" >&2 || true
done
exit $failed
