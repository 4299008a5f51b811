#!/usr/bin/env bash
# Peak memory of a long record stream through the data tools: N joint records through
#   motion-features | motion-mirror | motion-norm | motion-info
# for each N given (default 1000 and 10000). Prints a markdown table of each tool's peak RSS; in a
# streaming pipeline it must not grow with N.
#
#   bench/stream_rss.sh [N...]        env: BIPO_BUILD (build), WORK (/tmp/bipo_stream_rss)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIPO_BUILD:-$here/build}/bin
work=${WORK:-/tmp/bipo_stream_rss}
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000 10000)
mkdir -p "$work"
peak() { sed -n 's/.*Maximum resident set size (kbytes): //p' "$1" | awk '{ printf "%.1f MB", $1 / 1024 }'; }

echo "| records | frames | motion-features | motion-mirror | motion-norm | motion-info | wall |"
echo "|---|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
  data=$work/d$n
  [ -f "$data/all.txt" ] || "$bin/motion-synth" --clips "$n" --no-pack -q -o "$data"
  t0=$(date +%s.%N)
  /usr/bin/time -v -o "$work/f.time" "$bin/motion-features" "$data" 2>/dev/null |
    /usr/bin/time -v -o "$work/m.time" "$bin/motion-mirror" - |
    /usr/bin/time -v -o "$work/n.time" "$bin/motion-norm" - --mean "$data/Mean.npy" --std "$data/Std.npy" |
    /usr/bin/time -v -o "$work/i.time" "$bin/motion-info" - > "$work/info.txt"
  t1=$(date +%s.%N)
  summary=$(tail -n 1 "$work/info.txt")  # "N record(s), F frame(s)"
  [ "${summary%% *}" = "$n" ] || { echo "stream_rss.sh: motion-info saw '$summary', expected $n records" >&2; exit 1; }
  frames=$(echo "$summary" | sed 's/.*, \([0-9]*\) frame.*/\1/')
  echo "| $n | $frames | $(peak "$work/f.time") | $(peak "$work/m.time") |" \
       "$(peak "$work/n.time") | $(peak "$work/i.time") | $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f s", b - a }') |"
done
