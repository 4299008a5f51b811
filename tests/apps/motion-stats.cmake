set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(FIX ${CMAKE_CURRENT_SOURCE_DIR}/data/apps)
bipo_app_test(stats/help COMMAND motion-stats --help PASS_REGEX "Example:\n  motion-stats ")
bipo_app_test(stats/missing_input COMMAND ${CASE} fail
  "motion-stats: error: 'nope': no such file" [=[motion-stats nope --mean $TMP/out_mean.npy --std $TMP/out_std.npy]=])
bipo_app_test(stats/missing_output_flag COMMAND ${CASE} fail
  "motion-stats: error: --std is required (see --help)" [=[motion-stats $FIX/tokens.npy --mean $TMP/out_mean.npy]=])
bipo_app_test(stats/bad_flag_value COMMAND ${CASE} fail
  "motion-stats: error: --feat-bias: expected a number > 0, got -2 (see --help)"
  [=[motion-stats $FIX/tokens.npy --feat-bias -2 --mean $TMP/out_mean.npy --std $TMP/out_std.npy]=])
bipo_app_test(stats/wrong_kind COMMAND ${CASE} fail
  "motion-stats: error: '${FIX}/joints_nan.npy': record 0 ('joints_nan'): expected features, got joints of shape (4, 22, 3)"
  [=[motion-stats $FIX/joints_nan.npy --mean $TMP/out_mean.npy --std $TMP/out_std.npy]=])
bipo_app_test(stats/happy COMMAND ${CASE} ok [=[
  motion-stats $DATA/humanml3d-samples --split train --mean $TMP/mean.npy --std $TMP/std.npy --feat-bias 5
  motion-info $TMP/mean.npy >/dev/null 2>&1 || true
  test -s $TMP/mean.npy && test -s $TMP/std.npy
  motion-features $DATA/humanml3d-samples/new_joints/012314.npy | motion-stats --mean $TMP/m2.npy --std $TMP/s2.npy
  test -s $TMP/m2.npy
]=])
