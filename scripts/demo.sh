#!/usr/bin/env bash
# Sets up a fresh machine, builds the tools, and runs the main job on the embedded default:
# the shipped BiPO model (models/) generates a motion from text -> an H.264 MP4 preview.
# Usage: bash scripts/demo.sh [OUT.mp4]   (default out/demo.mp4)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/demo.mp4}
bash scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target motion-generate motion-render
mkdir -p "$(dirname "$out")"
export PATH="$PWD/build/bin:$PATH"
# The generated record carries its prompt as caption; motion-render draws it.
motion-generate --text "a person waves with the left hand" --seed 1 | motion-render -o "$out"
echo "demo: wrote $out"
