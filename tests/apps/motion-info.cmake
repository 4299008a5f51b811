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
# --root: a synthetic jump (joints, and the same clip as features) leaves the floor for at least 3
# frames; a wave does not; --rise changes the count; tokens have no root fields.
bipo_app_test(info/root_rise COMMAND ${CASE} ok [=[
  need motion-synth motion-features
  motion-synth --family jump --seed 1001 -o $TMP/jump.npy
  motion-synth --family wave_left --seed 1001 -o $TMP/wave.npy
  motion-info $TMP/jump.npy --root --json > $TMP/j.json
  python3 -c "import json,sys
j = json.load(open(sys.argv[1]))
assert j['root_rise_longest'] >= 3 and j['airborne_frames'] >= 3 and 0.8 < j['root_standing_m'] < 1.1, j" $TMP/j.json
  motion-features $TMP/jump.npy | motion-info --root --json > $TMP/f.json
  python3 -c "import json,sys
j = json.load(open(sys.argv[1]))
assert j['root_rise_longest'] >= 3, j" $TMP/f.json
  motion-info $TMP/wave.npy --root | grep -F "root rise max 0.000 m, 0 frame(s) >= 0.1 m (longest run 0), airborne 0"
  motion-info $TMP/jump.npy --root --rise 0.5 | grep -F " 0 frame(s) >= 0.5 m"
  motion-info $FIX/tokens.npy --root --json | grep -vq root_rise
]=])
bipo_app_test(info/root_rise_bad COMMAND ${CASE} fail
  "motion-info: error: --rise: expected a number > 0, got 0 (see --help)" [=[motion-info $FIX/tokens.npy --root --rise 0 -o $TMP/out.txt]=])
# --bones and --root need finite positions: a non-finite joint names the record, the flag and where.
bipo_app_test(info/bones_nonfinite COMMAND ${CASE} fail
  "joints_nan.npy': record 0 ('joints_nan'): --bones: joints contain a non-finite value nan at frame 2, joint 5"
  [=[motion-info $FIX/joints_nan.npy --bones -o $TMP/out.txt]=])
