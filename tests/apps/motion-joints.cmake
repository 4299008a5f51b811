set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(FIX ${CMAKE_CURRENT_SOURCE_DIR}/data/apps)
bipo_app_test(joints/help COMMAND motion-joints --help PASS_REGEX "Example:\n  motion-joints ")
bipo_app_test(joints/missing_input COMMAND ${CASE} fail
  "motion-joints: error: 'nope.npy': no such file" [=[motion-joints nope.npy -o $TMP/out.npy]=])
bipo_app_test(joints/bad_flag_value COMMAND ${CASE} fail
  "motion-joints: error: --split: dev not in {train,val,test,train_val,all} (see --help)"
  [=[motion-joints $DATA/humanml3d-samples --split dev -o $TMP/out.bipo]=])
bipo_app_test(joints/wrong_kind COMMAND ${CASE} fail
  "motion-joints: error: '${FIX}/joints_nan.npy': record 0 ('joints_nan'): expected features, got joints of shape (4, 22, 3)"
  [=[motion-joints $FIX/joints_nan.npy -o $TMP/out.npy]=])
bipo_app_test(joints/wrong_shape COMMAND ${CASE} fail
  "motion-joints: error: '${FIX}/vector.npy': expected joints [T, J, 3] or features [T, D] (float) or tokens [P, L] (integer), got (263,) float32"
  [=[motion-joints $FIX/vector.npy -o $TMP/out.npy]=])
bipo_app_test(joints/normalized_input COMMAND ${CASE} fail
  "record 0 ('012314'): features are normalized: denormalize them first (motion-norm --denormalize)"
  [=[motion-norm $DATA/humanml3d-samples/new_joint_vecs/012314.npy --stats $DATA/humanml3d-samples | motion-joints -o $TMP/out.npy]=])
bipo_app_test(joints/happy COMMAND ${CASE} ok [=[
  motion-joints $DATA/humanml3d-samples/new_joint_vecs/012314.npy -o $TMP/j.npy
  motion-info $TMP/j.npy | grep -F "joints   float32 (170, 22, 3)"
]=])
