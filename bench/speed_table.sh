#!/usr/bin/env bash
# One run, one table: generation and editing at the paper configuration (6 x 256, 14 layers, 16
# heads, random weights), ours and, when a copy of the official code and Debian's python3-torch
# are present, the official sample_batch (../shared/bench/official_gen_timing.py, used as it is),
# back to back in the same run and with the same allocator settings. Prints one markdown table with
# the ratios, and next to the times the floors of this machine, measured first (read bandwidth
# and GEMM rate on the part threads: bench_generate_torch --only-floors).
#
#   bench/speed_table.sh [OFFICIAL_SRC_DIR]
#   env: BIPO_BUILD (build), OFFICIAL (the fetched seoneun/BiPO; or the argument),
#        OFFICIAL_TIMER (../shared/bench/official_gen_timing.py), PYTHON (/usr/bin/python3),
#        REPEAT (3: best of our runs at batch 1), BATCH (32), PASSES (5: refinement passes timed
#        at batch BATCH and scaled to 25), OFFICIAL_REPEATS (3 at batch 1; 1 at batch BATCH)
#
# The official code is never copied into this repository: fetch it outside (for example
# git clone https://github.com/seoneun/BiPO /work/official/BiPO) and point OFFICIAL at it.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIPO_BUILD:-$here/build}/bin
official=${1:-${OFFICIAL:-}}
timer=${OFFICIAL_TIMER:-$here/../shared/bench/official_gen_timing.py}
py=${PYTHON:-/usr/bin/python3}
repeat=${REPEAT:-3}
batch=${BATCH:-32}
passes=${PASSES:-5}
orep=${OFFICIAL_REPEATS:-3}
config=${CONFIG:-paper}  # small or default: a quick smoke run of the script (no official side)
[ -x "$bin/bench_generate_torch" ] || {
  echo "speed_table.sh: $bin/bench_generate_torch is missing (cmake -DBIPO_BUILD_BENCH=ON, ninja bench_generate_torch)" >&2
  exit 1
}
# Both sides: glibc malloc keeps freed memory (the anchor of docs/performance.md).
export MALLOC_MMAP_THRESHOLD_=1073741824 MALLOC_TRIM_THRESHOLD_=4294967296
log=$(mktemp -d /tmp/bipo_speed.XXXXXX)

ms() {  # ms FILE LABEL: the ms/motion of the line starting with LABEL
  awk -v l="$2" 'index($0, "  " l) == 1 { for (i = 1; i <= NF; ++i) if ($i == "ms/motion") { print $(i - 1); exit } }' "$1"
}

echo "speed_table.sh: ours, batch 1 (best of $repeat)" >&2
# The floors in a process of their own: their 512 MiB read buffer would count in the peak RSS.
"$bin/bench_generate_torch" --config "$config" --only-floors > "$log/floors.txt"
/usr/bin/time -v "$bin/bench_generate_torch" --config "$config" --batch 1 --repeat "$repeat" --no-recompute \
  > "$log/ours1.txt" 2> "$log/ours1.time"
echo "speed_table.sh: ours, batch $batch ($passes refinement passes, scaled to 25)" >&2
"$bin/bench_generate_torch" --config "$config" --batch "$batch" --passes "$passes" --no-recompute > "$log/oursB.txt"

o1="" oB=""
if [ "$config" = paper ] && [ -n "$official" ] && [ -f "$timer" ] && "$py" -c "import torch" 2>/dev/null; then
  echo "speed_table.sh: official sample_batch, batch 1 x $orep, batch $batch x 1" >&2
  o1=$("$py" "$timer" "$official" 1 "$orep" | sed -n 's/.*median \([0-9.]*\) s\/batch.*/\1/p')
  oB=$("$py" "$timer" "$official" "$batch" 1 | sed -n 's/.* = \([0-9.]*\) s\/motion.*/\1/p')
else
  echo "speed_table.sh: no official side (give OFFICIAL=<seoneun/BiPO copy>, $timer and python3-torch)" >&2
fi

s() { awk -v x="$1" 'BEGIN { printf "%.2f s", x / 1000 }'; }
ratio() {  # ratio OFFICIAL_S OURS_MS
  if [ -z "$1" ] || [ -z "$2" ]; then echo "-"; else awk -v o="$1" -v m="$2" 'BEGIN { printf "%.2fx", o / (m / 1000) }'; fi
}
gen1=$(ms "$log/ours1.txt" "generate, full")
fast1=$(ms "$log/ours1.txt" "generate, --refine-passes")
ar1=$(ms "$log/ours1.txt" "AR phase, KV cache")
ref1=$(ms "$log/ours1.txt" "refinement (25 passes)")
fref1=$(ms "$log/ours1.txt" "refinement (--refine-passes")
inp1=$(ms "$log/ours1.txt" "edit, inpaint")
arm1=$(ms "$log/ours1.txt" "edit, arms")
arB=$(ms "$log/oursB.txt" "AR phase, KV cache")
refB=$(ms "$log/oursB.txt" "refinement (25 passes)")
frefB=$(ms "$log/oursB.txt" "refinement (--refine-passes")
genB=$(awk -v a="$arB" -v r="$refB" 'BEGIN { print a + r }')
fastB=$(awk -v a="$arB" -v r="$frefB" 'BEGIN { print a + r }')
rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$log/ours1.time")
# The floors, measured on this machine before the runs (bench_generate_torch --only-floors).
fl=$(grep '^  floors:' "$log/floors.txt")
read_gbs=$(echo "$fl" | sed -n 's/.*-thread read \([0-9.]*\) GB\/s.*/\1/p')
gemm=$(echo "$fl" | sed -n 's/.*-thread GEMM \([0-9.]*\) GFLOP\/s.*/\1/p')
fw=$(grep '^  floor AR phase' "$log/floors.txt")
weights_mb=$(echo "$fw" | sed -n 's/.* x \([0-9.]*\) MB of weights.*/\1/p')
ar_floor=$(echo "$fw" | sed -n 's/.*of weights) \([0-9.]*\) ms;.*/\1/p')
pass_gf=$(echo "$fw" | sed -n 's/.*passes x \([0-9.]*\) GFLOP.*/\1/p')
ref_floor=$(echo "$fw" | sed -n 's/.*GFLOP) \([0-9.]*\) ms$/\1/p')
gen_floor=$(awk -v a="$ar_floor" -v r="$ref_floor" 'BEGIN { printf "%.0f", a + r }')
# Per motion at batch B the AR steps are GEMMs too: 51 steps x 2 x the weights' elements, plus 25 passes.
motion_gf=$(awk -v w="$weights_mb" -v p="$pass_gf" 'BEGIN { printf "%.0f", 51 * 2 * w * 1e6 / 4 / 1e9 + 25 * p }')
motionB_floor=$(awk -v g="$motion_gf" -v r="$gemm" 'BEGIN { printf "%.0f", g / r * 1000 }')

echo
head -n 1 "$log/ours1.txt"
echo "machine: $(nproc) cores, $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1); $(date -u +%Y-%m-%d)"
echo
echo "| work | official | ours | official / ours | floor here |"
echo "|---|---|---|---|---|"
echo "| generate, batch 1 (exact) | ${o1:+$o1 s} | $(s "$gen1") (AR $(s "$ar1"), refinement $(s "$ref1")) | $(ratio "$o1" "$gen1") | ~$(s "$gen_floor") (AR ~$(s "$ar_floor") memory-bound, refinement ~$(s "$ref_floor") compute-bound) |"
echo "| generate, batch $batch (exact), per motion | ${oB:+$oB s} | $(s "$genB") (AR $(s "$arB"), refinement $(s "$refB"), est. from $passes passes) | $(ratio "$oB" "$genB") | ~$(s "$motionB_floor") ($motion_gf GFLOP at ~$gemm GFLOP/s) |"
echo "| generate, batch 1, --refine-passes 5 (not exact) | | $(s "$fast1") (refinement $(s "$fref1"), $(awk -v a="$ref1" -v b="$fref1" 'BEGIN { printf "%.1fx", a / b }') faster) | $(ratio "$o1" "$fast1") | |"
echo "| generate, batch $batch, --refine-passes 5, per motion | | $(s "$fastB") (refinement $(s "$frefB")) | $(ratio "$oB" "$fastB") | |"
echo "| inpaint (middle 50% of 49 tokens), batch 1 | | $(s "$inp1") | | |"
echo "| edit arms over 10 tokens, batch 1 | | $(s "$arm1") | | |"
echo
echo "Floors measured before the runs: ${fl#  floors: } (on the part threads); ${weights_mb} MB of Linear weights, $pass_gf GFLOP per refinement pass."
echo "Peak RSS of the batch-1 run (all of it, weights 664 MB): $((rss / 1024)) MB."
echo "Raw outputs: $log"
