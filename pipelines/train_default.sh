#!/usr/bin/env bash
# Trains the whole default stack that ships under models/ from nothing, with the project's own
# tools, on 2 CPU cores:
#   1. the synthetic dataset                 (motion-synth, seconds)
#   2. the built-in text encoder             (motion-train-text -> models/builtin_text.safetensors)
#   3. the part VQ-VAE tokenizer, in two runs (motion-train-vq):
#      vq      all six parts                  -> WORK_DIR/vq.tok
#      vqroot  the Root part retrained wider, the other five kept   -> models/tokenizer.tok
#   4. the T2M-style evaluator               (motion-train-eval -> models/evaluator.safetensors)
#   5. the BiPO transformer (+BA +PO)        (motion-train-bipo -> models/bipo.safetensors)
# The paper's ablation (baseline, +BA, +PO, +BA +PO) is pipelines/ablation.sh, with a recipe of its
# own (docs/default-model.md).
#
#   pipelines/train_default.sh [WORK_DIR] [MODELS_DIR]
#
#   WORK_DIR    run folders, logs and the dataset (default: work/default)
#   MODELS_DIR  where the four weight files go (default: models/)
#
# Environment. The defaults are the recipe of the next stack, whose tokenizer has the vqroot step
# (docs/default-model.md, "The next tokenizer"); the stack in models/ is the same recipe without
# it, STEPS="text vq eval bipo":
#   BIPO_BUILD    CMake build folder with bin/ (default: build)
#   TEXT_EPOCHS   20      VQ_ITERS 8700    VQ_WARMUP 300    VQ_BATCH 64    EVAL_ITERS 1000
#   VQ_MILESTONES 7700 (post-warm-up lr decay points, comma-separated)    VQ_GAMMA 0.05
#   VQ_EVAL_EVERY 250 (the tokenizer kept is the one of the lowest validation MPJPE)
#   VQ_ROOT_WIDTH 32 (the Root part's conv width = code dim)    VQ_WIDTH 64 (the other five parts')
#   VQROOT_WIDTH  64 (the retrained Root's, the paper's)    VQROOT_TRAJ 1 (root trajectory loss
#                 weight, --traj)    VQROOT_BATCH 64    VQROOT_ITERS 16000    VQROOT_WARMUP 300
#   VQROOT_MILESTONES 15000    (lr, gamma and validation as the vq run's; one thread: one part
#                 alone trains at about 20 it/s, 14 minutes)
#   VQ_INIT       the six-part tokenizer whose five non-Root parts the vqroot step keeps
#                 (default: WORK_DIR/vq.tok, the vq step's output); the one of the shipped file is
#                 models/tokenizer.tok of commit 2368bfe (docs/default-model.md)
#   BIPO_ITERS    4000    BIPO_BATCH 32    BIPO_DIM 128    BIPO_LAYERS 2    BIPO_HEADS 4
#   BIPO_LR       1e-3    BIPO_MILESTONES 3000 (comma-separated)    BIPO_GAMMA 0.2    BIPO_EVAL_EVERY 500
#   THREADS       2 (torch threads per job)
#   RANKS         with N > 1, every trainer runs data-parallel as N processes of one thread
#                 each (scripts/dist_local.sh; docs/distributed.md), the same training as one
#                 process but for the dropout draws, which are per rank. Unset: 1 for the text
#                 encoder, the tokenizer and the evaluator, 2 for the transformer (BIPO_RANKS
#                 sets that one alone), as the shipped files were made
#   STEPS         "text vq vqroot eval bipo": the steps to run, in this order (e.g. STEPS="vq
#                 vqroot" trains only the tokenizer)
# Each step is skipped when its output exists; delete the file to redo it. An interrupted run
# continues exactly where it stopped: the tokenizer and transformer runs save their state every
# 500 iterations (VQ_EVAL_EVERY for the tokenizer), and a rerun of this script passes --resume to a run
# folder that has one (the same recipe is then read back from it). Run folders: WORK_DIR/vq,
# WORK_DIR/vq_root and WORK_DIR/bipo (logs, loss and validation plots, checkpoints).
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)
build=${BIPO_BUILD:-$here/build}
work=${1:-$here/work/default}
models=${2:-$here/models}
bin=$build/bin
threads=${THREADS:-2}
ranks=${RANKS:-1}
bipo_ranks=${BIPO_RANKS:-${RANKS:-2}}
set_launch() {  # the launch prefix for $1 ranks: none for 1
  launch=()
  if [ "$1" -gt 1 ]; then launch=("$here/scripts/dist_local.sh" "$1" --threads 1 --); fi
}
set_launch "$ranks"
if [ "$ranks" -gt 1 ]; then vq_threads=1; else vq_threads=$threads; fi
export RANKS=$ranks
mkdir -p "$work" "$models"
# The model records the text encoder as "builtin" (the models/ default), not as a path.
export BIPO_MODELS_DIR=$models

for tool in motion-synth motion-train-text motion-train-vq motion-train-eval motion-train-bipo motion-plot; do
  [ -x "$bin/$tool" ] || { echo "train_default.sh: error: $bin/$tool is missing (ninja -C $build)" >&2; exit 1; }
done

data=$work/synthetic
if [ ! -f "$data/train.txt" ]; then
  BIPO_BUILD=$build "$here/pipelines/build_synthetic.sh" "$data"
fi

# shellcheck source=pipelines/bipo_recipe.sh
source "$here/pipelines/bipo_recipe.sh"
steps=" ${STEPS:-text vq vqroot eval bipo} "
step() { [[ $steps == *" $1 "* ]]; }

if step text && [ ! -f "$models/builtin_text.safetensors" ]; then
  "${launch[@]}" "$bin/motion-train-text" --data "$data" -o "$models/builtin_text.safetensors" \
    --epochs "${TEXT_EPOCHS:-20}" --seed 0 --threads 1
fi

# The tokenizer: the six parts (WORK_DIR/vq.tok), then the Root retrained at VQROOT_WIDTH with the
# other five kept bit for bit (--init --parts Root), whose best checkpoint is the tokenizer.
# Without vqroot in STEPS the six-part tokenizer is the one (the recipe of the stack shipped
# from 2026-12-18: STEPS="text vq eval bipo").
init=${VQ_INIT:-$work/vq.tok}
if step vq && [ ! -f "$models/tokenizer.tok" ]; then
  if [ ! -f "$init" ]; then
    resume=()
    [ -f "$work/vq/last.state" ] && resume=(--resume) && echo "train_default.sh: resuming $work/vq" >&2
    "${launch[@]}" "$bin/motion-train-vq" "$data" -o "$work/vq" --root-width "${VQ_ROOT_WIDTH:-32}" --width "${VQ_WIDTH:-64}" --batch "${VQ_BATCH:-64}" \
      --warmup "${VQ_WARMUP:-300}" --iters "${VQ_ITERS:-8700}" --milestones "${VQ_MILESTONES:-7700}" \
      --gamma "${VQ_GAMMA:-0.05}" --eval-every "${VQ_EVAL_EVERY:-250}" --val-clips 150 \
      --threads "$vq_threads" --seed 1 "${resume[@]}"
    cp "$work/vq/best.tok" "$init.partial" && mv "$init.partial" "$init"
  fi
  step vqroot || cp "$init" "$models/tokenizer.tok"
fi

if step vqroot && [ ! -f "$models/tokenizer.tok" ]; then
  [ -f "$init" ] || { echo "train_default.sh: error: the vqroot step needs the six-part tokenizer '$init' (the vq step's output, or VQ_INIT)" >&2; exit 1; }
  resume=()
  [ -f "$work/vq_root/last.state" ] && resume=(--resume) && echo "train_default.sh: resuming $work/vq_root" >&2
  OPENBLAS_NUM_THREADS=1 "$bin/motion-train-vq" "$data" -o "$work/vq_root" --init "$init" --parts Root \
    --root-width "${VQROOT_WIDTH:-64}" --width "${VQ_WIDTH:-64}" --traj "${VQROOT_TRAJ:-1}" --batch "${VQROOT_BATCH:-64}" \
    --warmup "${VQROOT_WARMUP:-300}" --iters "${VQROOT_ITERS:-16000}" --milestones "${VQROOT_MILESTONES:-15000}" \
    --gamma "${VQ_GAMMA:-0.05}" --eval-every "${VQ_EVAL_EVERY:-250}" --val-clips 150 \
    --threads 1 --seed 1 "${resume[@]}"
  cp "$work/vq_root/best.tok" "$models/tokenizer.tok"
fi

if step eval && [ ! -f "$models/evaluator.safetensors" ]; then
  OMP_NUM_THREADS=$vq_threads "${launch[@]}" "$bin/motion-train-eval" --data "$data" -o "$models/evaluator.safetensors" \
    --size small --seed 123 --decomp-iters "${EVAL_ITERS:-1000}" --match-iters "${EVAL_ITERS:-1000}"
fi

# The transformer, +BA +PO, one torch thread per process (BIPO_RANKS of them), run folder
# $work/bipo; it writes the checkpoint of the best validation loss.
if step bipo && [ ! -f "$models/bipo.safetensors" ]; then
  set_launch "$bipo_ranks"
  export RANKS=$bipo_ranks
  train_bipo train_default.sh "$data" "$work/bipo" "$models/bipo.safetensors" 1
  "$bin/motion-plot" "$work/bipo/log.csv" -y val_loss,val_ar --title "BiPO transformer: validation loss" \
    -o "$work/bipo/val.png" --log-level warn
fi
ls -la "$models" >&2
echo "train_default.sh: the default stack is in $models" >&2
