# CTest cases of motion-export, motion-import and motion-fix-feet.
set(IX_TMP ${PROJECT_BINARY_DIR}/tmp/app_interop)
file(MAKE_DIRECTORY ${IX_TMP})
set(IX_SAMPLE "\${BIPO_TEST_DATA:-\$BIPO_TEST_DATA_DEFAULT}/humanml3d-samples")
bipo_app_test(export/help COMMAND motion-export --help PASS_REGEX "Example:.*motion-export")
bipo_app_test(import/help COMMAND motion-import --help PASS_REGEX "Example:.*motion-import")
bipo_app_test(fix_feet/help COMMAND motion-fix-feet --help PASS_REGEX "Example:.*motion-fix-feet")
bipo_app_test(export/missing_input COMMAND sh -c "motion-export ${IX_TMP}/nope.npy -o ${IX_TMP}/x.bvh || echo failed-ok"
  PASS_REGEX "motion-export: error: '.*nope.npy': no such file\nfailed-ok")
bipo_app_test(export/bad_extension COMMAND sh -c
  "motion-synth --family walk --seconds 2 --seed 1 -o ${IX_TMP}/w.npy && (motion-export ${IX_TMP}/w.npy -o ${IX_TMP}/x.fbx || echo failed-ok) && (test -e ${IX_TMP}/x.fbx || echo no-output)"
  PASS_REGEX "unknown output format '.fbx' \\(expected .bvh, .glb or .npz, or --format\\)\nfailed-ok\nno-output")
bipo_app_test(export/bad_flag_value COMMAND sh -c "motion-export - --units km -o ${IX_TMP}/x.bvh || echo failed-ok"
  PASS_REGEX "motion-export: error: --units: km not in \\{m,cm\\} \\(see --help\\)\nfailed-ok")
bipo_app_test(export/wrong_shape COMMAND sh -c
  "test -d ${IX_SAMPLE} || exit 77\n(motion-export ${IX_SAMPLE}/Mean.npy -o ${IX_TMP}/bad.bvh || echo failed-ok) && (test -e ${IX_TMP}/bad.bvh || echo no-output)"
  PASS_REGEX "motion-export: error: '.*Mean.npy': expected joints .* got \\(263,\\) float32\nfailed-ok\nno-output")
# Happy paths: a synthetic walk's features -> BVH (pinned feet) -> import -> features; GLB.
bipo_app_test(export/walk_bvh_roundtrip COMMAND sh -c
  "motion-synth --family walk --seconds 3 --seed 2 -o - | motion-features -o ${IX_TMP}/walk.npy && motion-export ${IX_TMP}/walk.npy --fix-feet --axis z-up --units cm -o ${IX_TMP}/walk.bvh --log-level info && head -3 ${IX_TMP}/walk.bvh && motion-import ${IX_TMP}/walk.bvh --preset ours --features -o ${IX_TMP}/walk_back.npy --log-level info && motion-info ${IX_TMP}/walk_back.npy"
  PASS_REGEX "foot skating .* cm/s.*HIERARCHY\nROOT pelvis\n\\{.*preset ours.*z-up.*features.*\\(59, 263\\)")
bipo_app_test(export/glb COMMAND sh -c
  "test -d ${IX_SAMPLE} || exit 77\nmotion-export ${IX_SAMPLE}/new_joints/012314.npy --log-level info -o ${IX_TMP}/s.glb && head -c 4 ${IX_TMP}/s.glb"
  PASS_REGEX "wrote '.*s.glb' \\(170 frames\\)\nglTF")
bipo_app_test(fix_feet/filter COMMAND sh -c
  "test -d ${IX_SAMPLE} || exit 77\nmotion-fix-feet ${IX_SAMPLE}/new_joint_vecs/012314.npy --log-level info -o ${IX_TMP}/fixed.npy && motion-info ${IX_TMP}/fixed.npy"
  PASS_REGEX "foot skating [0-9.]+ -> [0-9.]+ cm/s.*joints.*\\(170, 22, 3\\)")
# AMASS / SMPL parameter export: NumPy loads the files, and motion-humanml3d (the AMASS reader
# and SMPL-H forward kinematics) reads the export back to the same bone directions.
set(IX_PY "${Python3_EXECUTABLE}")
if(NOT IX_PY)
  set(IX_PY python3)
endif()
set(IX_AMASS_PY ${CMAKE_CURRENT_SOURCE_DIR}/apps/amass_export.py)
bipo_app_test(export/help_amass_axes COMMAND motion-export --help
  PASS_REGEX "AMASS and SMPL files are Z up, in AMASS's axes: our Y-up \\(x, y, z\\) is written as \\(-x, z, y\\).*--body-model.*--betas.*--gender")
bipo_app_test(export/amass_bad_betas COMMAND sh -c "motion-export - --betas 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 -o ${IX_TMP}/x.npz || echo failed-ok"
  PASS_REGEX "motion-export: error: --betas: At Most 16 required but received 17.*failed-ok")
bipo_app_test(export/amass_missing_body_model COMMAND sh -c "motion-export - --body-model ${IX_TMP}/nope/model.npz -o ${IX_TMP}/x.npz || echo failed-ok"
  PASS_REGEX "motion-export: error: --body-model: File does not exist: .*nope/model.npz \\(see --help\\)\nfailed-ok")
bipo_app_test(export/amass_kit_rejected COMMAND sh -c
  "${IX_PY} ${IX_AMASS_PY} kit-joints ${IX_TMP}/kit.npy 2>/dev/null || exit 77\n(motion-export ${IX_TMP}/kit.npy -o ${IX_TMP}/kit.npz || echo failed-ok) && (test -e ${IX_TMP}/kit.npz || echo no-output)"
  PASS_REGEX "expected the 22-joint t2m skeleton \\(SMPL's body\\), got 'kit' \\(21 joints\\)\nfailed-ok\nno-output")
bipo_app_test(export/amass_numpy COMMAND sh -ec "
  ${IX_PY} -c 'import numpy' 2>/dev/null || exit 77
  motion-synth --family walk --seconds 3 --seed 2 | motion-features -o ${IX_TMP}/amass_walk.npy
  motion-export ${IX_TMP}/amass_walk.npy --in-place -o ${IX_TMP}/amass_walk.npz --log-level info
  ${IX_PY} ${IX_AMASS_PY} check ${IX_TMP}/amass_walk.npz
  motion-export ${IX_TMP}/amass_walk.npy --format smpl-params --betas 0.5 -1 --gender female -o ${IX_TMP}/smpl_walk.npz
  ${IX_PY} ${IX_AMASS_PY} check ${IX_TMP}/smpl_walk.npz"
  PASS_REGEX "wrote '.*amass_walk.npz' \\(amass, 60 frames at 20 fps, Z up.*amass npz: 60 frames, gender neutral, 20 fps, up axis z\n.*smpl npz: 60 frames, gender female, betas \\[ 0.5 -1.   0. \\]")
bipo_app_test(export/amass_humanml3d_roundtrip COMMAND sh -ec "
  ${IX_PY} -c 'import numpy' 2>/dev/null || exit 77
  rm -rf ${IX_TMP}/rt && mkdir -p ${IX_TMP}/rt/amass/KIT/1
  ${IX_PY} ${IX_AMASS_PY} body-model ${IX_TMP}/rt/smplh
  motion-synth --family walk --seconds 3 --seed 2 | motion-features | motion-joints -o ${IX_TMP}/rt/walk.npy
  motion-export ${IX_TMP}/rt/walk.npy --body-model ${IX_TMP}/rt/smplh/male/model.npz --gender male -o ${IX_TMP}/rt/amass/KIT/1/walk_poses.npz
  printf 'source_path,start_frame,end_frame,new_name\\n./pose_data/KIT/1/walk_poses.npy,0,1000,000000.npy\\n' > ${IX_TMP}/rt/index.csv
  motion-humanml3d --amass ${IX_TMP}/rt/amass --smplh ${IX_TMP}/rt/smplh --index ${IX_TMP}/rt/index.csv -o ${IX_TMP}/rt/h3d -q
  ${IX_PY} ${IX_AMASS_PY} compare ${IX_TMP}/rt/walk.npy ${IX_TMP}/rt/h3d/joints/000000.npy"
  PASS_REGEX "bone directions: [0-9.e+-]+ deg \\(one-child joints\\), [0-9.]+ deg \\(pelvis/spine3 children\\): ok")
# Foot contacts recomputed from the joints: on a HumanML3D clip they are its own contact channels
# (every row but the last, whose next frame the clip no longer has), so at most 4 flags change.
bipo_app_test(fix_feet/recompute_contacts COMMAND sh -c
  "test -d ${IX_SAMPLE} || exit 77\nmotion-fix-feet ${IX_SAMPLE}/new_joint_vecs/012314.npy --recompute-contacts --log-level info -o ${IX_TMP}/recomputed.bipo && motion-info --json ${IX_TMP}/recomputed.bipo"
  PASS_REGEX "contacts recomputed from the joints; foot skating [0-9.]+ cm/s with the features' own contacts, [0-4] of [0-9]+ foot-frames relabelled\n.*foot skating [0-9.]+ -> [0-9.]+ cm/s.*\"foot_skating\":\\{\"after_cm_s\":[0-9.e+-]+,\"before_cm_s\":[0-9.e+-]+,\"contacts\":\"joints\",\"features_contacts_cm_s\":[0-9.e+-]+,\"relabelled\":[0-4]\\}")
bipo_app_test(fix_feet/bad_contact_height COMMAND sh -c "motion-fix-feet - --contact-height -1 || echo failed-ok"
  PASS_REGEX "motion-fix-feet: error: --contact-height: .*-1.*\nfailed-ok")
bipo_app_test(export/bad_bone_lengths COMMAND sh -c "motion-export - --bone-lengths median -o ${IX_TMP}/x.bvh || echo failed-ok"
  PASS_REGEX "motion-export: error: --bone-lengths: median not in \\{clip,skeleton,off\\} \\(see --help\\)\nfailed-ok")
bipo_app_test(export/help_bone_lengths COMMAND motion-export --help
  PASS_REGEX "--bone-lengths MODE.*clip = every bone set to its median length over the clip")
# HumanML3D's own joints already have constant bone lengths: the projection keeps them (spread 0).
bipo_app_test(joints/bone_lengths COMMAND sh -c
  "test -d ${IX_SAMPLE} || exit 77\nmotion-joints ${IX_SAMPLE}/new_joint_vecs/012314.npy --bone-lengths clip | motion-info --bones\nmotion-joints ${IX_SAMPLE}/new_joint_vecs/012314.npy --bone-lengths bogus || echo failed-ok"
  PASS_REGEX "joints +float32 \\([0-9]+, 22, 3\\).*bone std/mean 0.0000 \\(worst 0.0000, .*--bone-lengths: bogus not in \\{clip,skeleton,off\\}.*failed-ok")
# Normalized features are no positions: motion-fix-feet and motion-export refuse them by name
# instead of recovering joints from them.
bipo_app_test(fix_feet/normalized_features COMMAND sh -c
  "test -d ${IX_SAMPLE} || exit 77\nmotion-norm ${IX_SAMPLE}/new_joint_vecs/012314.npy --stats ${IX_SAMPLE} | motion-fix-feet -o ${IX_TMP}/n.bipo || echo failed-ok\nmotion-norm ${IX_SAMPLE}/new_joint_vecs/012314.npy --stats ${IX_SAMPLE} | motion-export - -o ${IX_TMP}/n.bvh || echo failed-ok\ntest -e ${IX_TMP}/n.bvh || echo no-output"
  PASS_REGEX "motion-fix-feet: error: .*input: expected joints or unnormalized features, got features that are normalized \\(motion-norm --inverse first\\)\nfailed-ok\nmotion-export: error: .*expected joints or unnormalized features, got features that are normalized.*\nfailed-ok\nno-output")
