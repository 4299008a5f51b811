# CTest cases of motion-features (see app_case.sh for ok/fail).
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(FIX ${CMAKE_CURRENT_SOURCE_DIR}/data/apps)
bipo_app_test(features/help COMMAND motion-features --help
  PASS_REGEX "Example:\n  motion-features new_joints/012314.npy -o 012314.npy")
bipo_app_test(features/version COMMAND motion-features --version
  PASS_REGEX "^motion-features \\(bipo-motion\\) [0-9]+\\.[0-9]+")
bipo_app_test(features/missing_input COMMAND ${CASE} fail
  "motion-features: error: 'nope.npy': no such file" [=[motion-features nope.npy -o $TMP/out.npy]=])
bipo_app_test(features/bad_flag_value COMMAND ${CASE} fail
  "motion-features: error: Could not convert: --feet-threshold = abc (see --help)"
  [=[motion-features $FIX/joints_nan.npy --feet-threshold abc -o $TMP/out.npy]=])
bipo_app_test(features/unknown_flag COMMAND ${CASE} fail
  "motion-features: error: The following argument was not expected: --bogus (see --help)"
  [=[motion-features $FIX/joints_nan.npy --bogus -o $TMP/out.npy]=])
bipo_app_test(features/nan COMMAND ${CASE} fail
  "motion-features: error: '${FIX}/joints_nan.npy': record 0 ('joints_nan'): joints: expected finite values, got nan at frame 2, column 16"
  [=[motion-features $FIX/joints_nan.npy -o $TMP/out.npy]=])
bipo_app_test(features/wrong_shape COMMAND ${CASE} fail
  "motion-features: error: '${FIX}/joints_bad_shape.npy': record 0 ('joints_bad_shape'): no skeleton has 20 joints (t2m: 22, kit: 21)"
  [=[motion-features $FIX/joints_bad_shape.npy -o $TMP/out.npy]=])
bipo_app_test(features/wrong_kind COMMAND ${CASE} fail
  "motion-features: error: '${FIX}/tokens.npy': record 0 ('tokens'): expected joints, got tokens of shape (6, 4)"
  [=[motion-features $FIX/tokens.npy -o $TMP/out.bipo]=])
bipo_app_test(features/fortran_npy COMMAND ${CASE} fail
  "motion-features: error: '${FIX}/fortran.npy': Fortran-order arrays are not supported"
  [=[motion-features $FIX/fortran.npy -o $TMP/out.npy]=])
bipo_app_test(features/truncated_stream COMMAND ${CASE} fail
  "motion-features: error: <stdin>: record 0 ('walk_a'): truncated payload: expected 72 bytes, got 37"
  [=[head -c 300 $VER/record_stream_v1.bipo | motion-features -o $TMP/out.bipo]=])
bipo_app_test(features/empty_stdin COMMAND ${CASE} fail
  "motion-features: error: <stdin>: empty input, expected a record stream or a .npy image"
  [=[printf '' | motion-features - -o $TMP/out.bipo]=])
bipo_app_test(features/npy_output_needs_one_record COMMAND ${CASE} fail
  "a .npy output holds exactly one record, got a second one (record 1 '012314')"
  [=[motion-features $DATA/humanml3d-samples -o $TMP/out.npy]=])
bipo_app_test(features/happy COMMAND ${CASE} ok [=[
  motion-features $DATA/humanml3d-samples/new_joints/012314.npy -o $TMP/f.npy
  motion-info $TMP/f.npy | grep -F "features float32 (169, 263)"
  motion-features --split train $DATA/humanml3d-samples | motion-info | grep -F "2 record(s), 296 frame(s)"
]=])
