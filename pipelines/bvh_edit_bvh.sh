#!/usr/bin/env bash
# BVH -> edit -> BVH: bring a user's own motion in, regenerate part of it with BiPO, and export
# it again. Any motion-edit options can follow, e.g. --inpaint --text "..." or
# --frames 40:80 --parts L_Arm,R_Arm --text "waves with both hands".
# Usage: pipelines/bvh_edit_bvh.sh IN.bvh OUT.bvh EDIT-OPTIONS...
set -euo pipefail
in=${1:?usage: bvh_edit_bvh.sh IN.bvh OUT.bvh EDIT-OPTIONS...}
out=${2:?usage: bvh_edit_bvh.sh IN.bvh OUT.bvh EDIT-OPTIONS...}
shift 2
motion-import "$in" --features \
  | motion-edit "$@" \
  | motion-export --fix-feet -o "$out"
echo "bvh_edit_bvh: wrote $out" >&2
