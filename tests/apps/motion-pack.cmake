set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
bipo_app_test(pack/help COMMAND motion-pack --help PASS_REGEX "Example:\n  motion-pack HumanML3D/ -o humanml3d.h5")
bipo_app_test(pack/missing_input COMMAND ${CASE} fail
  "motion-pack: error: 'nope': no such dataset folder" [=[motion-pack nope -o $TMP/out.h5]=])
bipo_app_test(pack/bad_flag_value COMMAND ${CASE} fail
  "motion-pack: error: --split: dev not in {train,val,test,train_val,all} (see --help)"
  [=[motion-pack $DATA/humanml3d-samples --split dev -o $TMP/out.h5]=])
bipo_app_test(pack/no_output COMMAND ${CASE} fail
  "motion-pack: error: an HDF5 pack needs an output file: -o FILE.h5" [=[motion-pack $DATA/humanml3d-samples]=])
bipo_app_test(pack/happy COMMAND ${CASE} ok [=[
  motion-pack $DATA/humanml3d-samples -o $TMP/s.h5
  motion-pack --check $TMP/s.h5 | grep -F "3 clips, 497 frames, 263 dims at 20 fps, 0 captions, stats: yes"
  motion-pack --check $TMP/s.h5 | grep -F "train: 2 clips"
]=])
