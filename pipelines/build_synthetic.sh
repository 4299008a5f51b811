#!/bin/sh
# Builds the synthetic text-motion dataset from nothing (no downloads).
#
#   pipelines/build_synthetic.sh [OUT_DIR] [extra motion-synth flags...]
#
#   OUT_DIR    default: data/synthetic
#   flags      e.g. --small (48 clips, for tests), --clips 10000, --seed 7, --mirror
#
# Environment: BIPO_BUILD (default: build) is the CMake build folder; its bin/ must hold
# motion-synth (ninja -C build motion-synth). The result is a HumanML3D-layout folder:
# new_joints/ new_joint_vecs/ texts/ Mean.npy Std.npy train/val/test/train_val/all.txt.
set -eu

here=$(cd "$(dirname "$0")/.." && pwd)
build=${BIPO_BUILD:-$here/build}
out=${1:-data/synthetic}
[ $# -gt 0 ] && shift

synth=$build/bin/motion-synth
if [ ! -x "$synth" ]; then
  if command -v motion-synth >/dev/null 2>&1; then
    synth=motion-synth
  else
    echo "build_synthetic.sh: error: motion-synth not found in $build/bin or PATH (build it: ninja -C build motion-synth)" >&2
    exit 1
  fi
fi

# A half-built folder never looks finished: build next to the target, then rename.
tmp="$out.partial.$$"
rm -rf "$tmp"
trap 'rm -rf "$tmp"' EXIT INT TERM
mkdir -p "$(dirname "$out")"
"$synth" -o "$tmp" --threads "${BIPO_THREADS:-2}" "$@"
rm -rf "$out"
mv "$tmp" "$out"
trap - EXIT INT TERM
n=$(wc -l < "$out/all.txt")
echo "build_synthetic.sh: $n clips in $out" >&2
