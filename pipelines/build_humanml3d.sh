#!/bin/sh
# Builds HumanML3D from the user's downloads (see data_recipes/humanml3d/README.md).
#
#   pipelines/build_humanml3d.sh DOWNLOADS [OUT_DIR]
#
# DOWNLOADS must hold (names as the README says):
#   amass_data/<dataset>/...         the AMASS SMPL+H G .npz files, unpacked
#   body_models/smplh/{male,female}/model.npz
#   HumanML3D/                       a clone of github.com/EricGuo5513/HumanML3D (index.csv,
#                                    HumanML3D/texts.zip, HumanML3D/*.txt split files,
#                                    pose_data/humanact12.zip)
# OUT_DIR defaults to data/HumanML3D. BIPO_BUILD is the build folder (default: build).
set -eu

here=$(cd "$(dirname "$0")/.." && pwd)
build=${BIPO_BUILD:-$here/build}
dl=${1:?usage: build_humanml3d.sh DOWNLOADS [OUT_DIR]}
out=${2:-data/HumanML3D}
tool=$build/bin/motion-humanml3d
[ -x "$tool" ] || tool=motion-humanml3d
h3d=$dl/HumanML3D

for need in "$dl/amass_data" "$dl/body_models/smplh/male/model.npz" "$dl/body_models/smplh/female/model.npz" \
            "$h3d/index.csv" "$h3d/HumanML3D/texts.zip" "$h3d/HumanML3D/train.txt"; do
  if [ ! -e "$need" ]; then
    echo "build_humanml3d.sh: error: '$need' is missing (see data_recipes/humanml3d/README.md)" >&2
    exit 1
  fi
done

# HumanAct12 ships already converted inside the HumanML3D repository.
h12=""
if [ -f "$h3d/pose_data/humanact12.zip" ]; then
  mkdir -p "$out.work"
  if [ ! -d "$out.work/humanact12" ]; then
    (cd "$out.work" && unzip -q "$(cd "$h3d/pose_data" && pwd)/humanact12.zip")
  fi
  h12=$out.work/humanact12
fi

"$tool" --amass "$dl/amass_data" --smplh "$dl/body_models/smplh" --index "$h3d/index.csv" \
  ${h12:+--humanact12 "$h12"} --texts "$h3d/HumanML3D/texts.zip" --splits "$h3d/HumanML3D" \
  --pose-cache "$out.work/pose_data" --threads "${BIPO_THREADS:-2}" -o "$out"
echo "build_humanml3d.sh: $(ls "$out/new_joint_vecs" | wc -l) clips in $out" >&2
