set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(FIX ${CMAKE_CURRENT_SOURCE_DIR}/data/apps)
bipo_app_test(parts/help COMMAND motion-parts --help PASS_REGEX "Example:\n  motion-parts split ")
bipo_app_test(parts/missing_input COMMAND ${CASE} fail
  "motion-parts: error: 'nope.npy': no such file" [=[motion-parts split nope.npy -o $TMP/out.bipo]=])
bipo_app_test(parts/no_subcommand COMMAND ${CASE} fail
  "motion-parts: error: A subcommand is required (see --help)" [=[motion-parts]=])
bipo_app_test(parts/bad_flag_value COMMAND ${CASE} fail
  "record 0 ('012314'): unknown part 'Tail'"
  [=[motion-parts split $DATA/humanml3d-samples/new_joint_vecs/012314.npy --part Tail -o $TMP/out.bipo]=])
bipo_app_test(parts/merge_needs_all COMMAND ${CASE} fail
  "record 0 ('012314'): merge needs all parts [Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm], got meta.parts [\"L_Arm\"]"
  [=[motion-parts split $DATA/humanml3d-samples/new_joint_vecs/012314.npy --part L_Arm | motion-parts merge -o $TMP/out.npy]=])
bipo_app_test(parts/happy COMMAND ${CASE} ok [=[
  S=$DATA/humanml3d-samples
  motion-parts split $S/new_joint_vecs/012314.npy | motion-info | grep -F "parts    float32 (170, 287)"
  motion-parts split $S/new_joint_vecs/012314.npy | motion-parts merge -o $TMP/f.npy
  motion-info $TMP/f.npy | grep -F "(170, 263)"
  motion-parts layout | grep -c . | grep -qx 6
]=])
