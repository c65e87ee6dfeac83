#!/usr/bin/env bash
# scripts/setup.sh - install the Debian packages kneebench needs (only those
# missing), then configure and build into build/. Idempotent: a second run
# installs nothing and rebuilds incrementally. Used by quickstart.sh and test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(cmake g++ make pkg-config
  libsuitesparse-dev libopenblas0-pthread
  libosmesa6-dev libpng-dev libassimp-dev libopencv-dev fonts-dejavu-core
  libcairo2-dev libhdf5-dev libcyaml-dev libyaml-dev libcmocka-dev libopenmpi-dev openmpi-bin
  libzip-dev libxml2-dev libxlsxwriter-dev
  clang-14 libclang-rt-14-dev
  ffmpeg poppler-utils hdf5-tools chromium
  procps python3)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${#missing[@]} missing Debian packages: ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "setup: all Debian packages present"
fi

jobs=$(nproc 2>/dev/null || echo 2)
if [ ! -f build/CMakeCache.txt ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo
fi
cmake --build build -j "$jobs"
