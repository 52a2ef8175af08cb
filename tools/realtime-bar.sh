#!/usr/bin/env bash
# The real-time bar of issue 16, measured: the shipped default scene in `--realtime`, rendering at
# 320x240 and 30.3 frames per second (33 ticks a frame) on whatever EGL finds, with the lean outputs
# (frames and instruments.csv; probes.csv, the VTK series and reactions.csv off), over S seconds of
# simulated time (default 10), into out/realtime_bar/. Prints the pacing: ticks and frames per second,
# deadlines met (summary.json has the rest).
# A timing, not a test: the machine's load moves it (README "Real time in --realtime").
#   bash tools/realtime-bar.sh [S] [lapsph run options...]    e.g. bash tools/realtime-bar.sh 10 --threads 2
# LAPSPH_BIN=path/to/lapsph runs another build (to compare two builds, alternate their runs).
set -euo pipefail
cd "$(dirname "$0")/.."
duration="${1:-10}"
shift || true
[ -x build/lapsph ] || bash tools/build.sh release
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# the copy sits where the scene's relative data paths (../data/...) still resolve
mkdir -p "$work/assets/scenes"
ln -s "$PWD/assets/data" "$work/assets/data"
sed -e 's|"outputs": {"frame_rate": 50, "probes_csv": true, "particles_vtk": true}|"outputs": {"frame_rate": 30.303030303030305, "probes_csv": false, "particles_vtk": false, "surfaces_vtk": false, "reactions_csv": false}|' \
  assets/scenes/default.json > "$work/assets/scenes/realtime_bar.json"
if ! grep -q '"frame_rate": 30.303030303030305' "$work/assets/scenes/realtime_bar.json"; then
  echo "realtime-bar.sh: the default scene's outputs line changed; update the edit above" >&2
  exit 1
fi
"${LAPSPH_BIN:-./build/lapsph}" run "$work/assets/scenes/realtime_bar.json" --realtime --duration "$duration" --resolution 320x240 --out out/realtime_bar "$@"
