# The BiPO transformer recipe that pipelines/train_default.sh and pipelines/ablation.sh share,
# sourced by both. train_bipo trains one run; the BIPO_* environment variables set the recipe.
# Their defaults below are what made the shipped models/bipo.safetensors (with RANKS=2: dropout
# draws per rank); a script that sources this file may set other defaults first, as ablation.sh
# does for its cheaper recipe.
#
#   train_bipo TOOL DATA RUN_DIR OUTPUT SEED [motion-train-bipo flags...]
#
# TOOL names the caller in messages. Uses the caller's $bin, $models, $work and the array
# $launch (empty, or scripts/dist_local.sh for RANKS > 1). The run folder's log goes to
# RUN_DIR/train.log. A run folder with a saved state is resumed exactly (--resume), and
# OUTPUT is the checkpoint of the best validation loss.
: "${BIPO_DIM:=128}" "${BIPO_LAYERS:=2}" "${BIPO_HEADS:=4}" "${BIPO_ITERS:=4000}" "${BIPO_BATCH:=32}"
: "${BIPO_LR:=1e-3}" "${BIPO_MILESTONES:=3000}" "${BIPO_GAMMA:=0.2}" "${BIPO_EVAL_EVERY:=500}"
train_bipo() {
  local tool=$1 data=$2 run=$3 output=$4 seed=$5
  shift 5
  mkdir -p "$run"
  local resume=()
  [ -f "$run/last.state" ] && resume=(--resume) && echo "$tool: resuming $run" >&2
  "${launch[@]}" "$bin/motion-train-bipo" "$data" --split train --tokenizer "$models/tokenizer.tok" --text-encoder builtin \
    -o "$output" --run "$run" --cache-dir "$work/cache" \
    --embed-dim "$BIPO_DIM" --layers "$BIPO_LAYERS" --heads "$BIPO_HEADS" \
    --iters "$BIPO_ITERS" --batch "$BIPO_BATCH" --lr "$BIPO_LR" \
    --milestones "$BIPO_MILESTONES" --gamma "$BIPO_GAMMA" \
    --save-every 500 --eval-every "$BIPO_EVAL_EVERY" --val-items 150 --threads 1 --seed "$seed" \
    --log-level warn "${resume[@]}" "$@" >> "$run/train.log" 2>&1 ||
    { echo "$tool: error: motion-train-bipo failed for $run (log: $run/train.log)" >&2; tail -3 "$run/train.log" >&2; return 1; }
}
