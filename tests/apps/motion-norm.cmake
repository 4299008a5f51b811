set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(FIX ${CMAKE_CURRENT_SOURCE_DIR}/data/apps)
bipo_app_test(norm/help COMMAND motion-norm --help PASS_REGEX "Example:\n  motion-norm ")
bipo_app_test(norm/missing_input COMMAND ${CASE} fail
  "motion-norm: error: 'nope.npy': no such file"
  [=[motion-norm nope.npy --stats $DATA/humanml3d-samples -o $TMP/out.npy]=])
bipo_app_test(norm/missing_stats COMMAND ${CASE} fail
  "motion-norm: error: --mean and --std, or --stats is required (see --help)"
  [=[motion-norm $FIX/tokens.npy -o $TMP/out.npy]=])
bipo_app_test(norm/bad_flag_value COMMAND ${CASE} fail
  "motion-norm: error: --mean requires --std (see --help)"
  [=[motion-norm $FIX/tokens.npy --mean x.npy -o $TMP/out.npy]=])
bipo_app_test(norm/twice COMMAND ${CASE} fail
  "motion-norm: error: <stdin>: record 0 ('012314'): features are already normalized"
  [=[motion-norm $DATA/humanml3d-samples/new_joint_vecs/012314.npy --stats $DATA/humanml3d-samples | motion-norm --stats $DATA/humanml3d-samples -o $TMP/out.bipo]=])
bipo_app_test(norm/happy COMMAND ${CASE} ok [=[
  S=$DATA/humanml3d-samples
  motion-norm $S/new_joint_vecs/012314.npy --stats $S | motion-info | grep -F "normalized"
  motion-norm $S/new_joint_vecs/012314.npy --mean $S/Mean.npy --std $S/Std.npy | motion-norm -d --stats $S -o $TMP/back.npy
  test -s $TMP/back.npy
]=])
