#!/usr/bin/env bash
# One run, one table: a training step of the BiPO transformer at the paper configuration (6 x 256,
# 14 layers, 16 heads, random weights, random tokens), ours (bench_train_step: the trainer's own
# step) and, when a copy of the official code, an official-side timing script and Debian's
# python3-torch are present, the official step, back to back in the same run. Prints one markdown
# table with the ratio and the peak RSS of each side.
#
#   bench/train_step.sh [OFFICIAL_SRC_DIR OFFICIAL_TIMER]
#   env: BIPO_BUILD (build), PYTHON (/usr/bin/python3), BATCH (64), MICRO (16: micro-batch, gradient
#        accumulation; 0 = the whole batch at once), STEPS (1 timed step), WARMUP (1),
#        WARMUP_BATCH (MICRO: the warm-up steps are one micro-batch, which touches the activation
#        memory and the optimizer state at a fraction of a step's cost), CONFIG (paper; small or default for a quick run of our side alone)
#
# OFFICIAL_TIMER is a script you supply, called as
#   $PYTHON OFFICIAL_TIMER OFFICIAL_SRC_DIR BATCH MICRO STEPS WARMUP WARMUP_BATCH
# that prints a line with "median X s/step" and "peak RSS Y MB". Neither the official code nor
# such a script is part of this repository: fetch the code outside it (for example
# git clone https://github.com/seoneun/BiPO /work/official/BiPO).
#
# The thread setting is the caller's: the table records OPENBLAS_NUM_THREADS and torch's threads.
# On a shared 2-core machine run it as OPENBLAS_NUM_THREADS=1 bench/train_step.sh ...
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIPO_BUILD:-$here/build}/bin
official=${1:-}
timer=${2:-}
py=${PYTHON:-/usr/bin/python3}
batch=${BATCH:-64}
micro=${MICRO:-16}
steps=${STEPS:-1}
warmup=${WARMUP:-1}
wbatch=${WARMUP_BATCH:-$([ "$micro" -gt 0 ] && echo "$micro" || echo "$batch")}
config=${CONFIG:-paper}
[ -x "$bin/bench_train_step" ] || {
  echo "train_step.sh: $bin/bench_train_step is missing (cmake -DBIPO_BUILD_BENCH=ON, ninja bench_train_step)" >&2
  exit 1
}
log=$(mktemp -d /tmp/bipo_train_step.XXXXXX)
rss_mb() { sed -n 's/.*Maximum resident set size (kbytes): //p' "$1" | awk '{ printf "%.0f", $1 / 1024 }'; }
cpu_s() {  # user + system seconds of the whole process (warm-up included)
  awk -F': ' '/User time \(seconds\)/ { u = $2 } /System time \(seconds\)/ { s = $2 } END { printf "%.1f", u + s }' "$1"
}
share() { sed -n 's/.*Percent of CPU this job got: //p' "$1"; }

echo "train_step.sh: ours, $config, batch $batch, micro-batch $micro, $steps steps after $warmup warm-up of $wbatch" >&2
/usr/bin/time -v "$bin/bench_train_step" --config "$config" --batch "$batch" --micro-batch "$micro" \
  --steps "$steps" --warmup "$warmup" --warmup-batch "$wbatch" > "$log/ours.txt" 2> "$log/ours.time"
ours=$(sed -n 's/.*median \([0-9.]*\) s\/step.*/\1/p' "$log/ours.txt")
ours_rss=$(rss_mb "$log/ours.time") ours_cpu=$(cpu_s "$log/ours.time") ours_share=$(share "$log/ours.time")

off="" off_rss="" off_line="" off_cpu="" off_share=""
if [ "$config" = paper ] && [ -n "$official" ] && [ -f "$timer" ] && "$py" -c "import torch" 2>/dev/null; then
  echo "train_step.sh: official step, batch $batch, micro-batch $micro" >&2
  # The official side with glibc malloc keeping freed memory, as our tools do (keep_freed_memory()).
  MALLOC_MMAP_THRESHOLD_=1073741824 MALLOC_TRIM_THRESHOLD_=1073741824 /usr/bin/time -v \
    "$py" "$timer" "$official" "$batch" "$micro" "$steps" "$warmup" "$wbatch" > "$log/official.txt" 2> "$log/official.time"
  off_line=$(grep 'median' "$log/official.txt" | tail -n 1)
  off=$(sed -n 's/.*median \([0-9.]*\) s\/step.*/\1/p' <<< "$off_line")
  off_rss=$(rss_mb "$log/official.time") off_cpu=$(cpu_s "$log/official.time") off_share=$(share "$log/official.time")
else
  echo "train_step.sh: no official side (give OFFICIAL_SRC_DIR and OFFICIAL_TIMER, and python3-torch)" >&2
fi

echo
head -n 1 "$log/ours.txt"
[ -n "$off_line" ] && echo "$off_line"
echo "machine: $(nproc) cores, $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1); $(date -u +%Y-%m-%d)"
echo "OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-(unset)} OMP_NUM_THREADS=${OMP_NUM_THREADS:-(unset)}"
echo
echo "| work | official | ours | official / ours |"
echo "|---|---|---|---|"
ratio=$(if [ -n "$off" ] && [ -n "$ours" ]; then awk -v o="$off" -v m="$ours" 'BEGIN { printf "%.2fx", o / m }'; else echo "-"; fi)
echo "| training step, $config, batch $batch (micro-batches of $micro) | ${off:+$off s} | $ours s | $ratio |"
cratio=$(if [ -n "$off_cpu" ]; then awk -v o="$off_cpu" -v m="$ours_cpu" 'BEGIN { printf "%.2fx", o / m }'; else echo "-"; fi)
echo "| CPU time of the process (user + sys, start-up and warm-up included) | ${off_cpu:+$off_cpu s} | $ours_cpu s | $cratio |"
echo "| share of a core the process got (wall vs CPU time) | $off_share | $ours_share | |"
echo "| peak RSS of the process | ${off_rss:+$off_rss MB} | $ours_rss MB | |"
echo
echo "On a shared machine the CPU time is the steadier figure: the wall time also counts the time"
echo "the process waited for a core."
echo
echo "Raw outputs: $log"
