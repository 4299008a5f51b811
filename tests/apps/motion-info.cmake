set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(FIX ${CMAKE_CURRENT_SOURCE_DIR}/data/apps)
bipo_app_test(info/help COMMAND motion-info --help PASS_REGEX "Example:\n  motion-features new_joints/012314.npy \\| motion-info --json")
bipo_app_test(info/missing_input COMMAND ${CASE} fail
  "motion-info: error: 'nope.bipo': no such file" [=[motion-info nope.bipo -o $TMP/out.txt]=])
bipo_app_test(info/bad_flag_value COMMAND ${CASE} fail
  "motion-info: error: --log-level: loud not in {quiet,error,warn,info,debug} (see --help)"
  [=[motion-info $FIX/tokens.npy --log-level loud]=])
bipo_app_test(info/corrupt_stream COMMAND ${CASE} fail
  "motion-info: error: <stdin>: record 0 ('walk_a'): payload checksum mismatch"
  [=[
    (head -c 270 $VER/record_stream_v1.bipo
     printf X
     tail -c +272 $VER/record_stream_v1.bipo) | motion-info -o $TMP/out.txt
  ]=])
bipo_app_test(info/version_file COMMAND ${CASE} ok [=[
  motion-info $VER/record_stream_v1.bipo > $TMP/info.txt
  grep -F "walk_a     joints   float32 (3, 2, 3)" $TMP/info.txt
  grep -F "3 record(s)" $TMP/info.txt
  cat $VER/record_stream_v1.bipo $VER/record_stream_v1.bipo | motion-info --json | grep -c '"kind"' | grep -qx 6
  motion-info $FIX/tokens.npy --json | grep -F '"kind":"tokens"'
  motion-info $FIX/joints_nan.npy | grep -F "NONFINITE 1"
]=])
