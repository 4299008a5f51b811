# CTest cases of motion-export, motion-import and motion-fix-feet.
set(IX_TMP ${PROJECT_BINARY_DIR}/tmp/app_interop)
file(MAKE_DIRECTORY ${IX_TMP})
set(IX_SAMPLE ${BIPO_TEST_DATA_DEFAULT}/humanml3d-samples)
bipo_app_test(export/help COMMAND motion-export --help PASS_REGEX "Example:.*motion-export")
bipo_app_test(import/help COMMAND motion-import --help PASS_REGEX "Example:.*motion-import")
bipo_app_test(fix_feet/help COMMAND motion-fix-feet --help PASS_REGEX "Example:.*motion-fix-feet")
bipo_app_test(export/missing_input COMMAND sh -c "motion-export ${IX_TMP}/nope.npy -o ${IX_TMP}/x.bvh || echo failed-ok"
  PASS_REGEX "motion-export: error: '.*nope.npy': no such file\nfailed-ok")
bipo_app_test(export/bad_extension COMMAND sh -c
  "motion-synth --family walk --seconds 2 --seed 1 -o ${IX_TMP}/w.npy && (motion-export ${IX_TMP}/w.npy -o ${IX_TMP}/x.fbx || echo failed-ok) && (test -e ${IX_TMP}/x.fbx || echo no-output)"
  PASS_REGEX "unknown output format '.fbx' \\(expected .bvh or .glb\\)\nfailed-ok\nno-output")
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
