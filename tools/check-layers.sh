#!/usr/bin/env bash
# The arrows of README "Layout": a folder may include only itself and the folders below it,
#   engine < organ < build < render < app
# (src/<folder>/ and include/lapsph/<folder>/ alike). Prints every upward include and fails on one.
set -euo pipefail
cd "$(dirname "$0")/.."
layers=(engine organ build render app)
bad=0
for i in "${!layers[@]}"; do
  here=${layers[$i]}
  for above in "${layers[@]:$((i + 1))}"; do
    if grep -rn --include='*.h' --include='*.cpp' "#include \"lapsph/$above/" "src/$here" "include/lapsph/$here"; then
      echo "check-layers: $here includes $above (an upward arrow)" >&2
      bad=1
    fi
  done
done
[ "$bad" -eq 0 ] && echo "check-layers: no upward includes among ${layers[*]}"
exit "$bad"
