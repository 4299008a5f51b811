#!/usr/bin/env bash
# Sets up a fresh machine, builds the tools, and runs the main job on the embedded default:
# a procedural walk made by the project itself -> HumanML3D features -> an H.264 MP4 preview.
# Usage: bash scripts/demo.sh [OUT.mp4]   (default out/demo.mp4)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/demo.mp4}
bash scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target motion-synth motion-features motion-render
mkdir -p "$(dirname "$out")"
export PATH="$PWD/build/bin:$PATH"
# The synthetic clip's record carries its captions; motion-render draws the first one.
motion-synth --family walk --seconds 4 --seed 1 -o - | motion-features | motion-render -o "$out"
echo "demo: wrote $out"
