#!/usr/bin/env bash
# Re-renders the golden images in tests/golden/ (320x240, the last frame of 0.1 s of each scene, 0.3 s
# of mask_drag, whose probe is then pressed in and shows its contact points) and
# records the renderer and the CPU target of the build that made them. Run after a change that is meant to change the pictures, look
# at the new images, and commit them with the change. Usage: tools/refresh-goldens.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/build.sh release >/dev/null
export LP_NATIVE_VECTOR_WIDTH=256   # pin llvmpipe's SIMD width: the same pixels on every x86-64 machine
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for scene in default fig3_block kidney_mesh mask_drag; do
  duration=0.1; [ "$scene" = mask_drag ] && duration=0.3
  ./build/lapsph run "assets/scenes/$scene.json" --duration "$duration" --resolution 320x240 --out "$out/$scene" >/dev/null
  last=$(ls "$out/$scene"/frame_*.png | sort | tail -1)
  cp "$last" "tests/golden/$scene.png"
  renderer="$(grep -o '"gl_renderer": "[^"]*"' "$out/$scene/summary.json" | cut -d'"' -f4) | $(grep -o '"gl_version": "[^"]*"' "$out/$scene/summary.json" | cut -d'"' -f4)"
  echo "tests/golden/$scene.png  <- $scene, $(basename "$last"), $renderer"
done
cpu=$(grep -o '"cpu_target": "[^"]*"' "$out/default/summary.json" | cut -d'"' -f4)
printf '%s\ncpu: %s\n' "$renderer" "$cpu" > tests/golden/RENDERER.txt
