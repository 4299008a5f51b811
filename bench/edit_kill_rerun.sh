#!/usr/bin/env bash
# motion-edit --batch 32 over an N-record dataset folder (default 1000), killed with -9 partway
# and run again, as a batch job meets it (issue 17 "Load"; the CTest case faults/kill_edit_batch
# does the same with 96 records and also compares the bytes with an uninterrupted run).
#   1. a run with -o is killed at KILL_AT percent (default 50) of the time a first, timed run
#      took: the destination must then be absent (nothing partial);
#   2. the run again must give every record once, in the input's order;
#   3. the run again must be byte-identical to the first, uninterrupted run.
# Prints one markdown table row: records, the uninterrupted wall time and peak RSS, the time of
# the kill, and the checks.
#
#   bench/edit_kill_rerun.sh [N]     env: BIPO_BUILD (build), WORK (/tmp/bipo_edit_kill),
#                                    KILL_AT (50), THREADS (1), BATCH (32)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIPO_BUILD:-$here/build}/bin
work=${WORK:-/tmp/bipo_edit_kill}
n=${1:-1000}
kill_at=${KILL_AT:-50}
threads=${THREADS:-1}
batch=${BATCH:-32}
export OPENBLAS_NUM_THREADS=1
mkdir -p "$work"
data=$work/d$n
[ -f "$data/all.txt" ] || "$bin/motion-synth" --clips "$n" --no-pack -q -o "$data"
# the dataset folder lists its records in all.txt order; motion-edit keeps that order
"$bin/motion-info" "$data" | awk '$3 == "features" {print $2}' > "$work/names.in"
n_in=$(wc -l < "$work/names.in")
[ "$n_in" -ge "$n" ] || { echo "edit_kill_rerun.sh: the dataset has $n_in records, expected $n" >&2; exit 1; }
edit=("$bin/motion-edit" "$data" --inpaint --seed 1 --threads "$threads" --batch "$batch" --log-level error)

rm -f "$work/ref.bipo" "$work/out.bipo"
t0=$(date +%s%N)
/usr/bin/time -v -o "$work/ref.time" "${edit[@]}" -o "$work/ref.bipo"
ms=$((($(date +%s%N) - t0) / 1000000))
rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$work/ref.time" | awk '{ printf "%.0f MB", $1 / 1024 }')

"${edit[@]}" -o "$work/out.bipo" & pid=$!
kill_ms=$((ms * kill_at / 100))
sleep "$((kill_ms / 1000)).$(printf %03d $((kill_ms % 1000)))"
kill -9 "$pid" 2>/dev/null || true
rc=0
wait "$pid" || rc=$?
if [ "$rc" = 0 ]; then
  echo "edit_kill_rerun.sh: the run ended before the kill at $kill_ms ms; raise KILL_AT's margin" >&2
  exit 1
fi
[ ! -e "$work/out.bipo" ] || { echo "edit_kill_rerun.sh: the kill left a file at the destination" >&2; exit 1; }
# the killed run's temporary file beside the destination may stay (docs/apps.md "Faults")
stale=$(ls "$work" | grep -c '^out\.bipo\.tmp\.' || true)
rm -f "$work"/out.bipo.tmp.*

"${edit[@]}" -o "$work/out.bipo"
"$bin/motion-info" "$work/out.bipo" | awk '$3 == "features" {print $2}' > "$work/names.out"
cmp "$work/names.in" "$work/names.out" >/dev/null ||
  { echo "edit_kill_rerun.sh: the records of the run again differ from the input's" >&2; exit 1; }
dups=$(sort "$work/names.out" | uniq -d | wc -l)
cmp "$work/ref.bipo" "$work/out.bipo" ||
  { echo "edit_kill_rerun.sh: the run again differs from the uninterrupted run" >&2; exit 1; }
size=$(stat -c %s "$work/out.bipo")
echo "| records | batch | threads | uninterrupted | peak RSS | killed at | after the kill | run again |"
echo "|---|---|---|---|---|---|---|---|"
echo "| $n | $batch | $threads | $((ms / 1000)).$(printf %01d $((ms % 1000 / 100))) s | $rss | $((kill_ms / 1000)).$(printf %01d $((kill_ms % 1000 / 100))) s (exit $rc) | no destination file ($stale temporary file(s) beside it) | $(wc -l < "$work/names.out") records in order, $dups duplicated, $size bytes identical to the uninterrupted run |"
