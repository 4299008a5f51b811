set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
bipo_app_test(edit/help COMMAND motion-edit --help PASS_REGEX "Example:\n  motion-edit ")
bipo_app_test(edit/no_task COMMAND ${CASE} fail "Exactly 1 option from [--inpaint,--outpaint,--prefix,--suffix,--frames] is required"
  [=[motion-edit --model $DATA/parity/trans.safetensors nope.bipo -o $TMP/out.bipo]=])
bipo_app_test(edit/missing_input COMMAND ${CASE} fail "nope.bipo"
  [=[motion-edit --model $DATA/parity/trans.safetensors --inpaint nope.bipo -o $TMP/out.bipo]=])
bipo_app_test(edit/unknown_part COMMAND ${CASE} fail "unknown body part 'Tail'"
  [=[motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy -o $TMP/g.bipo
     motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --inpaint --parts L_Arm,Tail -o $TMP/out.bipo]=])
bipo_app_test(edit/window_outside COMMAND ${CASE} fail "frame window 100:300 is empty or outside the motion's 200 frames"
  [=[motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy -o $TMP/g.bipo
     motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --frames 100:300 -o $TMP/out.bipo]=])
bipo_app_test(edit/happy COMMAND ${CASE} ok [=[
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy -o $TMP/g.bipo
  motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --inpaint --seed 1 -o $TMP/i.bipo
  motion-info $TMP/i.bipo | grep -E 'cond0001 +tokens +int32 +\(6, 29\) .*edits 1'
  motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --frames 8:40,60:100 --parts L_Arm,R_Arm -o $TMP/p.bipo
  motion-info --json $TMP/p.bipo | grep -F '"edits":[{"frames":[8,40],"parts":["L_Arm","R_Arm"]}'
  motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --prefix --allow-length-change -o $TMP/x.bipo
]=])
