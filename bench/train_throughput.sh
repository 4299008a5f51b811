#!/usr/bin/env bash
# Training throughput of the shipped transformer configuration (the +BA +PO recipe of
# pipelines/ablation.sh: 6 x 64, 2 layers, 4 heads, batch 32, lr 1e-3, seed 1) for this build and
# an older one, interleaved in one run on the same data and seed: 1 process x 1 thread each, and
# this build as 2 processes x 1 thread (scripts/dist_local.sh). Prints one markdown table with
# it/s, the ratios, the peak RSS, and the largest difference between the two builds' loss curves
# (log.csv).
#
#   bench/train_throughput.sh OLD_BUILD_DIR
#   env: BIPO_BUILD (build), DATA (work/default/synthetic; built by pipelines/build_synthetic.sh when
#        missing), MODELS (models/), ITERS (150), ROUNDS (2), WORK (a temporary folder)
#
# OLD_BUILD_DIR is the build folder of another checkout, for example
#   git worktree add /work/wt-old <commit> && cmake -S /work/wt-old -B /work/wt-old/build -G Ninja \
#     -DCMAKE_BUILD_TYPE=Release && ninja -C /work/wt-old/build motion-train-bipo
# The rate is (ITERS - 1) / (time of ITERS iterations - time of 1 iteration), so the start-up
# (loading, caches, the closing validation and save) cancels out; both builds read warm caches.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
new=${BIPO_BUILD:-$here/build}/bin/motion-train-bipo
old=${1:?usage: bench/train_throughput.sh OLD_BUILD_DIR}/bin/motion-train-bipo
data=${DATA:-$here/work/default/synthetic}
models=${MODELS:-$here/models}
iters=${ITERS:-150}
rounds=${ROUNDS:-2}
work=${WORK:-$(mktemp -d /tmp/bipo_train_tp.XXXXXX)}
for b in "$new" "$old"; do [ -x "$b" ] || { echo "train_throughput.sh: $b is missing" >&2; exit 1; }; done
if [ ! -f "$data/train.txt" ]; then
  BIPO_BUILD=$(dirname "$(dirname "$new")") "$here/pipelines/build_synthetic.sh" "$data"
fi
export BIPO_MODELS_DIR=$models OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
mkdir -p "$work"

run() {  # run LABEL ITERS RANKS BINARY: one training run; prints its wall seconds
  local label=$1 n=$2 ranks=$3 bin=$4 launch=()
  local dir=$work/$label
  rm -rf "$dir"
  mkdir -p "$dir"
  [ "$ranks" -gt 1 ] && launch=("$here/scripts/dist_local.sh" "$ranks" --threads 1 --)
  local t0 t1
  t0=$(date +%s.%N)
  /usr/bin/time -v "${launch[@]}" "$bin" "$data" --split train --tokenizer "$models/tokenizer.tok" \
    --text-encoder builtin -o "$dir/model.safetensors" --run "$dir" --cache-dir "$work/cache_${label%%_*}" \
    --embed-dim 64 --layers 2 --heads 4 --iters "$n" --batch 32 --lr 1e-3 --milestones 900 --gamma 0.2 \
    --save-every 500 --eval-every 500 --val-items 150 --threads 1 --seed 1 --log-every 1 --log-level warn \
    > "$dir/train.log" 2> "$dir/time.txt"
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f\n", b - a }'
}
rss() { sed -n 's/.*Maximum resident set size (kbytes): //p' "$work/$1/time.txt" | awk '{ printf "%.0f", $1 / 1024 }'; }

# Caches (token and caption caches, per build) and the start-up time of each setup.
for label in old new; do
  bin=$old; [ $label = new ] && bin=$new
  run "${label}_warm" 1 1 "$bin" > /dev/null
done
declare -A sum_n sum_1
for setup in old new dist; do sum_n[$setup]=0 sum_1[$setup]=0; done
for ((r = 1; r <= rounds; r++)); do
  for setup in old new dist; do
    bin=$new ranks=1
    [ $setup = old ] && bin=$old
    [ $setup = dist ] && ranks=2
    label=${setup}_r$r
    [ $setup = dist ] && label=new_dist_r$r  # the dist runs share this build's caches
    t1=$(run "${label}_one" 1 "$ranks" "$bin")
    tn=$(run "$label" "$iters" "$ranks" "$bin")
    echo "train_throughput.sh: round $r, $setup: $iters iterations in $tn s, 1 iteration in $t1 s" >&2
    sum_n[$setup]=$(awk -v a="${sum_n[$setup]}" -v b="$tn" 'BEGIN { print a + b }')
    sum_1[$setup]=$(awk -v a="${sum_1[$setup]}" -v b="$t1" 'BEGIN { print a + b }')
  done
done
rate() { awk -v n="$iters" -v r="$rounds" -v tn="${sum_n[$1]}" -v t1="${sum_1[$1]}" \
  'BEGIN { printf "%.3f", (n - 1) * r / (tn - t1) }'; }
old_r=$(rate old) new_r=$(rate new) dist_r=$(rate dist)
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2fx", a / b }'; }

# Loss curves: the largest absolute difference per column between two log.csv files.
curve_diff() {
  awk -F, 'NR == FNR { if (FNR > 1) for (i = 3; i <= NF; ++i) a[FNR, i] = $i; next }
           FNR > 1 { for (i = 3; i <= NF; ++i) { if ($i == "nan" || a[FNR, i] == "nan") continue
                     d = $i - a[FNR, i]; if (d < 0) d = -d; if (d > m) { m = d; at = FNR - 1; col = i } } ; rows = FNR - 1 }
           END { printf "%.3g (row %d, column %d of %d rows)", m, at, col, rows }' "$1" "$2"
}

echo
echo "machine: $(nproc --all) cores, $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1); $(date -u +%Y-%m-%d)"
echo "OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 --threads 1; $iters iterations x $rounds rounds, interleaved"
echo "old: $old"
echo "new: $new"
echo
echo "| setup | it/s | vs old 1 x 1 | peak RSS |"
echo "|---|---|---|---|"
echo "| old build, 1 process x 1 thread | $old_r | 1.00x | $(rss old_r1) MB |"
echo "| this build, 1 process x 1 thread | $new_r | $(ratio "$new_r" "$old_r") | $(rss new_r1) MB |"
echo "| this build, 2 processes x 1 thread | $dist_r | $(ratio "$dist_r" "$old_r") | $(rss new_dist_r1) MB (largest rank) |"
echo
echo "Loss curves (log.csv, columns loss..val_bi), largest absolute difference:"
echo "- old vs this build, 1 x 1: $(curve_diff "$work/old_r1/log.csv" "$work/new_r1/log.csv")"
echo "- this build 1 x 1, round 1 vs round 2: $( [ "$rounds" -gt 1 ] && curve_diff "$work/new_r1/log.csv" "$work/new_r2/log.csv" || echo -)"
echo "- this build 1 x 1 vs 2 x 1: $(curve_diff "$work/new_r1/log.csv" "$work/new_dist_r1/log.csv")"
echo "Run folders: $work"
