set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(FIX ${CMAKE_CURRENT_SOURCE_DIR}/data/apps)
bipo_app_test(mirror/help COMMAND motion-mirror --help PASS_REGEX "Example:\n  motion-mirror ")
bipo_app_test(mirror/missing_input COMMAND ${CASE} fail
  "motion-mirror: error: 'nope.npy': no such file" [=[motion-mirror nope.npy -o $TMP/out.npy]=])
bipo_app_test(mirror/bad_flag_value COMMAND ${CASE} fail
  "motion-mirror: error: Could not convert: --keep-name = maybe (see --help)"
  [=[motion-mirror $FIX/joints_nan.npy --keep-name=maybe -o $TMP/out.npy]=])
bipo_app_test(mirror/nan COMMAND ${CASE} fail
  "motion-mirror: error: '${FIX}/joints_nan.npy': record 0 ('joints_nan'): joints: expected finite values, got nan at frame 2, column 16"
  [=[motion-mirror $FIX/joints_nan.npy -o $TMP/out.npy]=])
bipo_app_test(mirror/wrong_kind COMMAND ${CASE} fail
  "motion-mirror: error: '${FIX}/tokens.npy': record 0 ('tokens'): expected joints or features, got tokens"
  [=[motion-mirror $FIX/tokens.npy -o $TMP/out.npy]=])
bipo_app_test(mirror/happy COMMAND ${CASE} ok [=[
  motion-mirror $DATA/humanml3d-samples/new_joint_vecs/012314.npy -o $TMP/m.bipo
  motion-info --json $TMP/m.bipo | grep -F '"name":"M012314"'
  motion-mirror $TMP/m.bipo | motion-mirror -o $TMP/mm.npy
  motion-mirror $DATA/humanml3d-samples/new_joints/M010655.npy | motion-info | grep -F "010655     joints   float32 (128, 22, 3)"
]=])
