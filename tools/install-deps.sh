#!/usr/bin/env bash
# Installs the Debian 12 packages lapsph needs, only when one is missing (so a second run is fast).
# Run as root (or with sudo available).
set -euo pipefail

packages=(
  cmake g++ ninja-build pkg-config
  libeigen3-dev nlohmann-json3-dev zlib1g-dev libassimp-dev libopencv-dev libbullet-dev libgdcm-dev libopenigtlink-dev
  libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri libepoxy-dev
  libgtest-dev libbenchmark-dev
)
# tools/test.sh asan: the sanitizer build is clang's, with libFuzzer for the fuzz harnesses
if [ "${1:-release}" = asan ]; then packages+=(clang libclang-rt-14-dev); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "lapsph: installing missing packages: ${missing[*]}"
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null; then sudo="sudo"; else
    echo "lapsph: these packages are missing and this is not root: ${missing[*]}" >&2
    exit 2
  fi
fi
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
