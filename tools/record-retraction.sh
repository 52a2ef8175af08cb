#!/usr/bin/env bash
# Re-records the retraction task's two shipped sessions (assets/scenes/recordings/retraction_*.csv.gz)
# from their motions: the expert's is the scene's own keyframes; the novice's is the same until the
# jaws have closed (0.4 s), then pitches the edge up twice as far (0.32 rad) five times as fast (by
# 0.6 s) and holds. Each run stops where its task is decided, so each recording ends there, as a live
# session does. A replay reproduces its session bit for bit only within one build, so run this
# after a change to the physics that moves where they are decided, and check the outcomes
# (tests/test_scenarios.cpp). Usage: tools/record-retraction.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/build.sh release >/dev/null
out=$(mktemp -d)
novice=assets/scenes/.retraction_novice_motion.json   # beside the scene: its data paths are relative to it
trap 'rm -rf "$out" "$novice"' EXIT
expert_last='{"time": 0.9, "insertion": 0.134, "jaw_deg": 35, "pitch": 0.16}'
novice_last='{"time": 0.6, "insertion": 0.134, "jaw_deg": 35, "pitch": 0.32}'
grep -qF "$expert_last" assets/scenes/retraction.json || { echo "record-retraction: the expert's last keyframe is not in assets/scenes/retraction.json" >&2; exit 1; }
sed "s/$expert_last/$novice_last/" assets/scenes/retraction.json > "$novice"
for who in expert novice; do
  scene=assets/scenes/retraction.json; [ "$who" = novice ] && scene=$novice
  ./build/lapsph run "$scene" --resolution 64x48 --out "$out/$who" | grep '^task'
  gzip -n -9 -c "$out/$who/instruments.csv" > "assets/scenes/recordings/retraction_$who.csv.gz"
done
