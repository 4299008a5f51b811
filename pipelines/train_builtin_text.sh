#!/usr/bin/env bash
# Reproduces models/builtin_text.safetensors, the built-in text encoder's weights:
#   1. builds the synthetic text-motion dataset with motion-synth (HumanML3D layout, texts/);
#   2. trains the word BiGRU text encoder contrastively against a motion encoder on its train
#      split (motion-train-text) and reports motion -> text retrieval on the test split.
# Deterministic for the same seed and thread count.
#
#   pipelines/train_builtin_text.sh [BUILD_DIR] [OUT]   (defaults: build, models/builtin_text.safetensors)
# Environment: CLIPS (default 600), EPOCHS (4), SEED (0), THREADS (1), DATA (a work folder).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
out="${2:-$here/models/builtin_text.safetensors}"
clips="${CLIPS:-600}"
epochs="${EPOCHS:-4}"
seed="${SEED:-0}"
threads="${THREADS:-1}"
data="${DATA:-$build/tmp/synthetic_text_data}"

for tool in motion-synth motion-train-text; do
  if [ ! -x "$build/bin/$tool" ]; then
    echo "train_builtin_text: $build/bin/$tool is missing (ninja -C $build $tool)" >&2
    exit 1
  fi
done

if [ ! -f "$data/train.txt" ]; then
  echo "train_builtin_text: building the synthetic dataset ($clips clips + mirrors) in $data" >&2
  "$build/bin/motion-synth" --clips "$clips" --mirror --seed "$seed" --threads "$threads" -q -o "$data"
fi
mkdir -p "$(dirname "$out")"
"$build/bin/motion-train-text" --data "$data" -o "$out" --epochs "$epochs" --seed "$seed" --threads "$threads"
echo "train_builtin_text: wrote $out" >&2
