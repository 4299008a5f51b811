#!/usr/bin/env bash
# The paper's ablation on the synthetic dataset: four BiPO transformers trained with one recipe
# on MODELS_DIR's tokenizer and text encoder, then evaluated by motion-eval with its evaluator on
# the test split:
#   baseline   part-based, unidirectional only     --no-bidirectional --no-occlusion
#   +BA        bidirectional pass                  --no-occlusion
#   +PO        Partial Occlusion                   --no-bidirectional
#   +BA +PO    both (the shipped model's flags; pipelines/train_default.sh trains that one)
#
#   pipelines/ablation.sh [WORK_DIR] [MODELS_DIR] [RUN...]
#
# WORK_DIR (default work/default, as train_default.sh) must hold the synthetic dataset. Everything
# goes to ABLATION_DIR (default WORK_DIR/ablation):
#   bipo_<run>_s<seed>/          each run: model.safetensors (its best validation checkpoint), log.csv, loss.png
#   eval_<run>_s<seed>_{ar,refine}.md   its two evaluations: AR only, and AR + refinement (the paper's)
#   ablation.md                  the table: the Real motion row, then one row per run and decoding
#   ablation_val.png             the AR validation loss of every run (the one every row has)
# RUN names (baseline ba po ba_po) train only those runs and skip the evaluation. A run that has
# its model is not trained again; an interrupted one continues exactly from its last saved state.
#
# Environment:
#   the recipe     BIPO_ITERS 1200, BIPO_BATCH 32, BIPO_DIM 64, BIPO_LAYERS 2, BIPO_HEADS 4,
#                  BIPO_LR 1e-3, BIPO_MILESTONES 900, BIPO_GAMMA 0.2, BIPO_EVAL_EVERY 100: the
#                  ablation's own defaults, smaller than the shipped transformer's (train_default.sh)
#   The defaults of the recipe, SEEDS and TRAIN_CLIPS are those of the table in docs/default-model.md.
#   SEEDS          "1 2": training seeds, each row trained once per seed
#   TRAIN_CLIPS    300: train on the first N clips of the train split only (the regime where PO, a
#                  regulariser, should show, and where each run's validation loss flattens within
#                  the budget): a dataset folder WORK_DIR/synthetic_firstN of links with a shorter
#                  train.txt; validation and test stay whole. TRAIN_CLIPS= (empty) trains on the
#                  whole train split.
#   ABLATION_DIR   where it all goes (default WORK_DIR/ablation_firstN; with TRAIN_CLIPS=, WORK_DIR/ablation)
#   RANKS 1, BIPO_BUILD, JOBS 2 (runs trained or evaluated at once, one core each)
#   REPEATS 20 (motion-eval repeats, the protocol's), MM on|off (MultiModality, default off: it
#   multiplies an evaluation's time by about 8), EVAL_ARGS (more motion-eval flags, e.g.
#   "--batch-size 8" for a dataset of few test clips).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${BIPO_BUILD:-$here/build}
work=${1:-$here/work/default}
models=${2:-$here/models}
bin=$build/bin
# RANKS=N > 1: each training runs data-parallel as N one-thread processes (scripts/dist_local.sh).
launch=()
if [ "${RANKS:-1}" -gt 1 ]; then launch=("$here/scripts/dist_local.sh" "$RANKS" --threads 1 --); fi
data=$work/synthetic
export BIPO_MODELS_DIR=$models
[ -f "$data/train.txt" ] || { echo "ablation.sh: error: no dataset in $data (run pipelines/train_default.sh first)" >&2; exit 1; }
needed=(tokenizer.tok builtin_text.safetensors)
[ $# -gt 2 ] || needed+=(evaluator.safetensors)
for f in "${needed[@]}"; do
  [ -f "$models/$f" ] || { echo "ablation.sh: error: $models/$f is missing (run pipelines/train_default.sh first)" >&2; exit 1; }
done
for tool in motion-train-bipo motion-eval motion-plot; do
  [ -x "$bin/$tool" ] || { echo "ablation.sh: error: $bin/$tool is missing (ninja -C $build)" >&2; exit 1; }
done
adir=${ABLATION_DIR:-$work/ablation}
train_data=$data
TRAIN_CLIPS=${TRAIN_CLIPS-300}
if [ -n "$TRAIN_CLIPS" ]; then
  n_train=$(grep -c . "$data/train.txt")
  [ "$TRAIN_CLIPS" -ge 1 ] && [ "$TRAIN_CLIPS" -le "$n_train" ] ||
    { echo "ablation.sh: error: TRAIN_CLIPS=$TRAIN_CLIPS: expected 1..$n_train (the train split's clips)" >&2; exit 1; }
  train_data=$work/synthetic_first$TRAIN_CLIPS
  adir=${ABLATION_DIR:-$work/ablation_first$TRAIN_CLIPS}
  if [ ! -f "$train_data/train.txt" ]; then
    mkdir -p "$train_data"
    for e in "$data"/*; do
      [ "$(basename "$e")" = train.txt ] || ln -sfn "$(cd "$(dirname "$e")" && pwd)/$(basename "$e")" "$train_data/"
    done
    # The non-empty lines, as counted above. awk reads the whole list: head would close the pipe
    # early, and pipefail would end the script.
    awk -v n="$TRAIN_CLIPS" 'length && k < n { print; k++ }' "$data/train.txt" > "$train_data/train.txt.tmp"
    mv "$train_data/train.txt.tmp" "$train_data/train.txt"
  fi
fi
mkdir -p "$adir"
# The ablation's recipe (its table in docs/default-model.md); bipo_recipe.sh fills in the rest.
: "${BIPO_DIM:=64}" "${BIPO_ITERS:=1200}" "${BIPO_MILESTONES:=900}" "${BIPO_EVAL_EVERY:=100}"
# shellcheck source=pipelines/bipo_recipe.sh
source "$here/pipelines/bipo_recipe.sh"
read -r -a seeds <<< "${SEEDS:-1 2}"
names=(baseline ba po ba_po)
flags=("--no-bidirectional --no-occlusion" "--no-occlusion" "--no-bidirectional" "")
declare -A flag_of
for k in "${!names[@]}"; do flag_of[${names[$k]}]=${flags[$k]}; done
declare -A label_of=([baseline]="baseline (part-based, unidirectional)" [ba]="+ BA" [po]="+ PO" [ba_po]="+ BA + PO")
only=("${@:3}")
train() {  # name seed flags...
  local name=$1 seed=$2; shift 2
  local run=$adir/bipo_${name}_s$seed
  [ -f "$run/model.safetensors" ] && return 0
  train_bipo ablation.sh "$train_data" "$run" "$run/model.safetensors" "$seed" "$@" || return 1
  echo "ablation.sh: trained $name (seed $seed)" >&2
}
jobs=${JOBS:-2}
running=0
throttle() {  # after starting a background job: wait for one when JOBS are running
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then wait -n || fail=1; running=$((running - 1)); fi
}
fail=0
runs=("${names[@]}")
[ ${#only[@]} -gt 0 ] && runs=("${only[@]}")
for name in "${runs[@]}"; do
  [ -n "${flag_of[$name]+x}" ] || { echo "ablation.sh: error: unknown run '$name' (expected ${names[*]})" >&2; exit 1; }
done
for seed in "${seeds[@]}"; do
  for name in "${runs[@]}"; do
    # shellcheck disable=SC2086
    train "$name" "$seed" ${flag_of[$name]} &
    throttle
  done
done
while [ "$running" -gt 0 ]; do wait -n || fail=1; running=$((running - 1)); done
[ "$fail" -eq 0 ] || { echo "ablation.sh: error: a training failed" >&2; exit 1; }
[ ${#only[@]} -gt 0 ] && exit 0
# The validation curves of every run in one plot.
curves=() labels=()
for seed in "${seeds[@]}"; do
  for name in "${names[@]}"; do
    curves+=("$adir/bipo_${name}_s$seed/log.csv")
    label="${label_of[$name]}"
    if [ ${#seeds[@]} -gt 1 ]; then label="$label, seed $seed"; fi
    labels+=(--label "$label")
  done
done
"$bin/motion-plot" "${curves[@]}" -y val_ar "${labels[@]}" \
  --title "ablation: AR validation loss ($BIPO_ITERS iterations, $BIPO_DIM wide, $BIPO_LAYERS layers${TRAIN_CLIPS:+, $TRAIN_CLIPS train clips})" \
  --y-label "validation loss, AR pass" -o "$adir/ablation_val.png" --log-level warn
# Each run is evaluated twice: AR only (--no-refine) and AR + refinement (the paper's decoding).
# JOBS evaluations at once, each on one core (torch and OpenBLAS one thread each).
evaluate() {  # name seed decoding(ar|refine)
  local name=$1 seed=$2 dec=$3 extra=() what="AR + refinement"
  [ "$dec" = ar ] && extra=(--no-refine) && what="AR only"
  local label="${label_of[$name]}"
  if [ ${#seeds[@]} -gt 1 ]; then label="$label, seed $seed"; fi
  local out=$adir/eval_${name}_s${seed}_$dec
  [ -f "$out.md" ] && return 0
  # shellcheck disable=SC2086
  OPENBLAS_NUM_THREADS=1 "$bin/motion-eval" --data "$data" --split test --model "$adir/bipo_${name}_s$seed/model.safetensors" \
    --tokenizer "$models/tokenizer.tok" --evaluator "$models/evaluator.safetensors" --threads 1 \
    --repeats "${REPEATS:-20}" --mm "${MM:-off}" --seed 123 "${extra[@]}" \
    ${EVAL_ARGS:-} --label "$label, $what" -o "$out.md" 2> "$out.log" ||
    { echo "ablation.sh: error: evaluating $name (seed $seed, $what) failed (log: $out.log)" >&2; return 1; }
  echo "ablation.sh: evaluated $name (seed $seed, $what)" >&2
}
running=0
for dec in ar refine; do
  for seed in "${seeds[@]}"; do
    for name in "${names[@]}"; do
      evaluate "$name" "$seed" "$dec" &
      throttle
    done
  done
done
while [ "$running" -gt 0 ]; do wait -n || fail=1; running=$((running - 1)); done
[ "$fail" -eq 0 ] || { echo "ablation.sh: error: an evaluation failed" >&2; exit 1; }
# One table: the header and the Real motion row of the first file, then every method row.
{
  head -n 3 "$adir/eval_baseline_s${seeds[0]}_ar.md"
  for dec in ar refine; do
    for seed in "${seeds[@]}"; do
      for name in "${names[@]}"; do sed -n '4,$p' "$adir/eval_${name}_s${seed}_$dec.md"; done
    done
  done
} > "$adir/ablation.md.tmp"
mv "$adir/ablation.md.tmp" "$adir/ablation.md"
echo "ablation.sh: table in $adir/ablation.md, validation curves in $adir/ablation_val.png (logs: $adir/eval_*.log)" >&2
