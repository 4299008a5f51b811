#!/usr/bin/env bash
# Data-parallel scaling on this machine: the default transformer configuration (the shipped
# models/bipo.safetensors recipe: 64 x 2 layers, 4 heads, batch 32) trained for ITERS steps as
# 1 process x 2 threads, 1 process x 1 thread and 2 processes x 1 thread, back to back in one
# run, and the same for the default tokenizer configuration (motion-train-vq, batch 64). Wall
# time includes each run's start-up (loading, caches). Prints a markdown table of it/s, the
# speed-up of 2 x 1 over 1 x 2 (the issue's comparison), and the scaling efficiency of 2 x 1
# over 1 x 1 (2-process rate / (2 x 1-process rate)).
#
#   bench/dist_scaling.sh [WORK_DIR]      (default: /tmp/bipo_dist_bench)
#   env: BIPO_BUILD (build), ITERS (60), VQ_ITERS (40)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIPO_BUILD:-$here/build}/bin
work=${1:-/tmp/bipo_dist_bench}
iters=${ITERS:-60}
vq_iters=${VQ_ITERS:-40}
mkdir -p "$work"
[ -f "$work/data/train.txt" ] || "$bin/motion-synth" --small -q -o "$work/data" --clips 400
export BIPO_MODELS_DIR=$here/models
"$bin/motion-tokenize" "$work/data" --split train -o "$work/train.bipo" --threads 2 2>/dev/null

rate() {  # rate LABEL ITERS COMMAND...: prints it/s of the command's wall time
  local label=$1 n=$2; shift 2
  local t0 t1
  t0=$(date +%s.%N)
  "$@" > "$work/$label.log" 2>&1 || { echo "bench: $label failed:" >&2; tail -5 "$work/$label.log" >&2; exit 1; }
  t1=$(date +%s.%N)
  python3 -c "print(f'{$n / ($t1 - $t0):.3f}')"
}

bipo=("$bin/motion-train-bipo" "$work/train.bipo" --cache-dir "$work/cache" --embed-dim 64 --layers 2 --heads 4
      --batch 32 --save-every 100000 --log-level warn --seed 1)
vq=("$bin/motion-train-vq" "$work/data" --root-width 32 --width 64 --batch 64 --warmup 1 --iters "$vq_iters"
    --eval-every 100000 --val-clips 1 --log-level warn --seed 1)
# A first short run fills the caption cache, so that neither timed run pays for it.
"${bipo[@]}" -o "$work/warm.safetensors" --iters 1 --threads 2 > /dev/null 2>&1
b1=$(rate bipo_1x2 "$iters" env OMP_NUM_THREADS=2 "${bipo[@]}" --iters "$iters" -o "$work/b1.safetensors" --threads 2)
b11=$(rate bipo_1x1 "$iters" env OMP_NUM_THREADS=1 "${bipo[@]}" --iters "$iters" -o "$work/b11.safetensors" --threads 1)
b2=$(rate bipo_2x1 "$iters" "$here/scripts/dist_local.sh" 2 --threads 1 -- "${bipo[@]}" --iters "$iters" \
       -o "$work/b2.safetensors" --threads 1)
v1=$(rate vq_1x2 "$vq_iters" env OMP_NUM_THREADS=2 "${vq[@]}" -o "$work/vq1" --threads 2)
v11=$(rate vq_1x1 "$vq_iters" env OMP_NUM_THREADS=1 "${vq[@]}" -o "$work/vq11" --threads 1)
v2=$(rate vq_2x1 "$vq_iters" "$here/scripts/dist_local.sh" 2 --threads 1 -- "${vq[@]}" -o "$work/vq2" --threads 1)
echo "| trainer (default config) | 1 process x 2 threads | 1 process x 1 thread | 2 processes x 1 thread | 2x1 / 1x2 | efficiency 2x1 vs 1x1 |"
echo "|---|---|---|---|---|---|"
python3 - "$b1" "$b11" "$b2" "$v1" "$v11" "$v2" <<'PY'
import sys
b1, b11, b2, v1, v11, v2 = map(float, sys.argv[1:])
print(f"| motion-train-bipo (64x2, batch 32) | {b1:.2f} it/s | {b11:.2f} it/s | {b2:.2f} it/s | {b2 / b1:.2f} | {b2 / (2 * b11):.2f} |")
print(f"| motion-train-vq (32/64 wide, batch 64) | {v1:.2f} it/s | {v11:.2f} it/s | {v2:.2f} it/s | {v2 / v1:.2f} | {v2 / (2 * v11):.2f} |")
PY
