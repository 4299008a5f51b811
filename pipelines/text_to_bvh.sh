#!/usr/bin/env bash
# text -> motion -> BVH: generate a motion from a caption, pin its feet, export it for a DCC tool.
# Usage: pipelines/text_to_bvh.sh "a person walks forward and waves with the left hand" OUT.bvh [SEED]
# Needs motion-generate and motion-export in PATH (build/bin) and the shipped model
# (models/bipo.safetensors + tokenizer.tok + builtin_text.safetensors, or $BIPO_MODELS_DIR).
set -euo pipefail
text=${1:?usage: text_to_bvh.sh TEXT OUT.bvh [SEED]}
out=${2:?usage: text_to_bvh.sh TEXT OUT.bvh [SEED]}
seed=${3:-0}
motion-generate --text "$text" --seed "$seed" --as features \
  | motion-export --fix-feet --axis z-up --units cm -o "$out"
echo "text_to_bvh: wrote $out" >&2
