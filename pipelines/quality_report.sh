#!/bin/sh
# Motion quality after decoding (docs/default-model.md): bone-length spread before and after the
# projection, foot skating before and after recomputing the contacts and cleaning, and how far
# the root leaves the floor (motion-info --root: a jump's flight), per family.
#
#   pipelines/quality_report.sh [OUT_DIR]        default OUT_DIR: work/quality
#
# Prompts: the first caption of PER_FAMILY (default 4) motion-synth clips of each of the 26
# families (clip seeds 1001, 1002, ...), one generation each with the shipped default model
# (motion-generate --seed SEED, default 1); FAMILIES="walk jog" picks fewer. Environment: BIPO_BUILD (default: build) is the CMake
# build folder whose bin/ holds the tools. Prints the markdown tables on stdout; the per-record
# files stay in OUT_DIR.
set -eu

here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIPO_BUILD:-$here/build}/bin
out=${1:-work/quality}
per=${PER_FAMILY:-4}
seed=${SEED:-1}
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}

families=${FAMILIES:-"walk jog walk_backward side_step_left side_step_right turn_left turn_right circle_clockwise
circle_counterclockwise step_over jump squat jumping_jacks bow clap stretch wave_left wave_right
raise_left_arm raise_right_arm raise_both_arms kick_left kick_right stand_left_leg stand_right_leg combo"}

mkdir -p "$out"
: >"$out/prompts.txt"
: >"$out/families.txt"
for f in $families; do
  s=1001
  while [ "$s" -lt $((1001 + per)) ]; do
    "$bin/motion-synth" --family "$f" --seed "$s" --text "$out/caps.txt" -o /dev/null
    head -1 "$out/caps.txt" | cut -d'#' -f1 >>"$out/prompts.txt"
    echo "$f" >>"$out/families.txt"
    s=$((s + 1))
  done
done
rm -f "$out/caps.txt"

"$bin/motion-generate" --text-file "$out/prompts.txt" --seed "$seed" --threads 1 -o "$out/gen.bipo" --log-level warn
"$bin/motion-info" "$out/gen.bipo" --bones --json >"$out/bones_decoded.jsonl"
"$bin/motion-joints" "$out/gen.bipo" --bone-lengths clip | "$bin/motion-info" --bones --json >"$out/bones_projected.jsonl"
"$bin/motion-fix-feet" "$out/gen.bipo" --log-level warn | "$bin/motion-info" --json >"$out/feet_given.jsonl"
"$bin/motion-fix-feet" "$out/gen.bipo" --recompute-contacts --log-level warn | "$bin/motion-info" --json >"$out/feet_recomputed.jsonl"
"$bin/motion-joints" "$out/gen.bipo" --bone-lengths clip | "$bin/motion-info" --root --json >"$out/root.jsonl"
python3 "$here/pipelines/quality_report.py" "$out"
