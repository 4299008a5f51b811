#!/usr/bin/env bash
# The paper's ablation on the synthetic dataset: four BiPO transformers trained with the same
# budget on the shipped tokenizer and text encoder, then evaluated by motion-eval with the shipped
# evaluator on the test split:
#   baseline   part-based, unidirectional only     --no-bidirectional --no-occlusion
#   +BA        bidirectional pass                  --no-occlusion
#   +PO        Partial Occlusion                   --no-bidirectional
#   +BA +PO    both (the shipped models/bipo.safetensors is this run)
#
#   pipelines/ablation.sh [WORK_DIR] [MODELS_DIR] [RUN...]
#
# RUN names (baseline ba po ba_po) train only those runs and skip the evaluation; the ba_po run
# writes MODELS_DIR/bipo.safetensors (its run folder is WORK_DIR/bipo_ba_po/).
# WORK_DIR (default work/default, as train_default.sh) must hold the synthetic dataset; the runs go
# to WORK_DIR/bipo_<name>/, each run's two evaluations (AR only, AR + refinement) to
# WORK_DIR/eval_<name>_{ar,refine}.md and the whole table to WORK_DIR/ablation.md.
# The validation curves of the four runs (AR validation loss, the one every row has) go to
# WORK_DIR/ablation_val.png (motion-plot).
# Environment: RANKS 1, BIPO_BUILD, BIPO_ITERS 1200, BIPO_BATCH 32, BIPO_DIM 64, BIPO_LAYERS 2,
# BIPO_HEADS 4, BIPO_LR 1e-3, BIPO_MILESTONES 900, BIPO_GAMMA 0.2 (as train_default.sh), JOBS 2 (runs trained or evaluated at once, one core each),
# REPEATS 20 (motion-eval repeats, the protocol's), MM on|off (MultiModality, default off: at the
# default size one plain repeat takes ~30 s on a core, and --mm on adds ~70 min per evaluation),
# EVAL_ARGS (more motion-eval flags, e.g. "--batch-size 8" for a dataset of few test clips).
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

names=(baseline ba po ba_po)
flags=("--no-bidirectional --no-occlusion" "--no-occlusion" "--no-bidirectional" "")
declare -A flag_of
for k in "${!names[@]}"; do flag_of[${names[$k]}]=${flags[$k]}; done
output_of() { if [ "$1" = ba_po ]; then echo "$models/bipo.safetensors"; else echo "$work/bipo_$1/model.safetensors"; fi; }
only=("${@:3}")

train() {  # name flags...
  local name=$1; shift
  local out
  out=$(output_of "$name")
  [ -f "$out" ] && return 0
  mkdir -p "$work/bipo_$name"
  # An interrupted run continues exactly from its last saved state (every 500 iterations).
  local resume=()
  [ -f "$work/bipo_$name/last.state" ] && resume=(--resume) && echo "ablation.sh: resuming $work/bipo_$name" >&2
  "${launch[@]}" "$bin/motion-train-bipo" "$data" --split train --tokenizer "$models/tokenizer.tok" --text-encoder builtin \
    -o "$out" --run "$work/bipo_$name" --cache-dir "$work/cache" \
    --embed-dim "${BIPO_DIM:-64}" --layers "${BIPO_LAYERS:-2}" --heads "${BIPO_HEADS:-4}" \
    --iters "${BIPO_ITERS:-1200}" --batch "${BIPO_BATCH:-32}" --lr "${BIPO_LR:-1e-3}" \
    --milestones "${BIPO_MILESTONES:-900}" --gamma "${BIPO_GAMMA:-0.2}" \
    --save-every 500 --eval-every 500 --val-items 150 --threads 1 --seed 1 --log-level warn "${resume[@]}" "$@" \
    >> "$work/bipo_$name/train.log" 2>&1
  echo "ablation.sh: trained $name" >&2
}

# The caption cache is shared: encode it once before the parallel runs.
jobs=${JOBS:-2}
running=0
throttle() {  # after starting a background job: wait for one when JOBS are running
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then wait -n; running=$((running - 1)); fi
}
runs=("${names[@]}")
[ ${#only[@]} -gt 0 ] && runs=("${only[@]}")
for name in "${runs[@]}"; do
  [ -n "${flag_of[$name]+x}" ] || { echo "ablation.sh: error: unknown run '$name' (expected ${names[*]})" >&2; exit 1; }
  # shellcheck disable=SC2086
  train "$name" ${flag_of[$name]} &
  throttle
done
wait
[ ${#only[@]} -gt 0 ] && exit 0
# The four validation curves in one plot.
"$bin/motion-plot" "$work"/bipo_{baseline,ba,po,ba_po}/log.csv -y val_ar \
  --label baseline --label "+BA" --label "+PO" --label "+BA +PO" \
  --title "ablation: AR validation loss (${BIPO_ITERS:-1200} iterations, ${BIPO_DIM:-64} wide, ${BIPO_LAYERS:-2} layers)" \
  --y-label "validation loss, AR pass" -o "$work/ablation_val.png" --log-level warn

# Each run is evaluated twice: AR only (--no-refine) and AR + refinement (the paper's decoding).
# JOBS evaluations at once, each on one core (torch and OpenBLAS one thread each).
declare -A label_of=([baseline]="baseline (part-based, unidirectional)" [ba]="+ BA" [po]="+ PO" [ba_po]="+ BA + PO")
evaluate() {  # name decoding(ar|refine)
  local name=$1 dec=$2 extra=() what="AR + refinement"
  [ "$dec" = ar ] && extra=(--no-refine) && what="AR only"
  OPENBLAS_NUM_THREADS=1 "$bin/motion-eval" --data "$data" --split test --model "$(output_of "$name")" \
    --tokenizer "$models/tokenizer.tok" --evaluator "$models/evaluator.safetensors" --threads 1 \
    --repeats "${REPEATS:-20}" --mm "${MM:-off}" --seed 123 "${extra[@]}" \
    ${EVAL_ARGS:-} --label "${label_of[$name]}, $what" -o "$work/eval_${name}_$dec.md" 2> "$work/eval_${name}_$dec.log"
  echo "ablation.sh: evaluated $name ($what)" >&2
}
running=0
for dec in ar refine; do
  for name in "${names[@]}"; do
    evaluate "$name" "$dec" &
    throttle
  done
done
wait
# One table: the header and the Real motion row of the first file, then every method row.
{
  head -n 3 "$work/eval_baseline_ar.md"
  for dec in ar refine; do
    for name in "${names[@]}"; do sed -n '4,$p' "$work/eval_${name}_$dec.md"; done
  done
} > "$work/ablation.md.tmp"
mv "$work/ablation.md.tmp" "$work/ablation.md"
echo "ablation.sh: table in $work/ablation.md (per-run logs: $work/eval_*.log)" >&2
