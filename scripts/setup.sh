#!/usr/bin/env bash
# Installs every Debian package that bipo-motion needs to build, test and run.
# Idempotent: when everything is present it only checks and returns in well under a second.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libtorch-dev libgloo-dev libeigen3-dev libopencv-dev libhdf5-dev
  libcli11-dev libfmt-dev catch2 zlib1g-dev nlohmann-json3-dev libicu-dev
  ffmpeg libopenblas0-pthread unzip
  python3 python3-numpy python3-dev pybind11-dev
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages already installed"
  exit 0
fi

echo "setup: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup: done"
