#!/usr/bin/env bash
# Prepares a HumanML3D-layout dataset folder: joints -> features -> statistics -> a preview.
#
#   pipelines/prepare_dataset.sh [-n N] [--split SPLIT] [--no-preview] DATASET OUT
#
# Writes into OUT/:
#   features.bipo      record stream: the features of every clip of SPLIT, re-extracted from
#                      DATASET/new_joints/ (motion-features), captions included
#   Mean.npy, Std.npy  HumanML3D statistics over those features (motion-stats)
#   summary.txt        one line per clip (motion-info)
#   preview.mp4        the first N clips (default 4) side by side (motion-render)
#
# The motion-* tools are taken from $PATH (add build/bin to it). Exits non-zero on the first
# failing step and leaves the outputs of the steps that succeeded.
set -euo pipefail

usage() { sed -n '2,/^set -e/p' "$0" | sed -e '$d' -e 's/^# \{0,1\}//'; exit "${1:-0}"; }

n_preview=4
split=all
preview=1
args=()
while [ $# -gt 0 ]; do
  case $1 in
    -n) n_preview=$2; shift 2 ;;
    --split) split=$2; shift 2 ;;
    --no-preview) preview=0; shift ;;
    -h|--help) usage 0 ;;
    -*) echo "prepare_dataset.sh: error: unknown option '$1'" >&2; exit 2 ;;
    *) args+=("$1"); shift ;;
  esac
done
[ ${#args[@]} -eq 2 ] || { echo "prepare_dataset.sh: error: expected DATASET and OUT, got ${#args[@]} argument(s)" >&2; exit 2; }
dataset=${args[0]}
out=${args[1]}
case $n_preview in ''|*[!0-9]*) echo "prepare_dataset.sh: error: -n expects a count, got '$n_preview'" >&2; exit 2 ;; esac
[ -d "$dataset/new_joints" ] || { echo "prepare_dataset.sh: error: '$dataset': no new_joints/ folder" >&2; exit 1; }
if [ $preview -eq 1 ] && ! command -v motion-render >/dev/null; then
  echo "prepare_dataset.sh: error: motion-render not found on PATH (use --no-preview)" >&2
  exit 1
fi

mkdir -p "$out"
log() { echo "prepare_dataset.sh: $*" >&2; }

log "features of split '$split' -> $out/features.bipo"
motion-features "$dataset" --split "$split" -o "$out/features.bipo"

log "statistics -> $out/Mean.npy, $out/Std.npy"
motion-stats "$out/features.bipo" --mean "$out/Mean.npy" --std "$out/Std.npy" --log-level warn

motion-info "$out/features.bipo" -o "$out/summary.txt"
log "$(tail -n 1 "$out/summary.txt")"

if [ $preview -eq 1 ] && [ "$n_preview" -gt 0 ]; then
  # The first N clips of the split: record streams concatenate, so one motion-features call
  # per clip builds the preview stream.
  ids=$(motion-info "$out/features.bipo" --json | head -n "$n_preview" |
        sed -n 's/.*"name":"\([^"]*\)".*/\1/p')
  [ -n "$ids" ] || { echo "prepare_dataset.sh: error: no clips to preview" >&2; exit 1; }
  tmp=$(mktemp "$out/.preview.XXXXXX")
  trap 'rm -f "$tmp"' EXIT
  for id in $ids; do motion-features "$dataset/new_joints/$id.npy"; done > "$tmp"
  log "preview of $(echo $ids | wc -w) clip(s) -> $out/preview.mp4"
  motion-render "$tmp" -o "$out/preview.mp4"
fi
log "done"
