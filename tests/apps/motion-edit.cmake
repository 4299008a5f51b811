include(${CMAKE_CURRENT_LIST_DIR}/tiny_bipo.cmake)
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
bipo_app_test(edit/help COMMAND motion-edit --help PASS_REGEX "Example:\n  motion-tokenize clip.npy \\| motion-edit ")
bipo_app_test(edit/no_task COMMAND ${CASE} fail "Exactly 1 option from [--inpaint,--outpaint,--prefix,--suffix,--frames] is required"
  [=[need motion-edit
     motion-edit --model $DATA/parity/trans.safetensors nope.bipo -o $TMP/out.bipo]=])
bipo_app_test(edit/missing_input COMMAND ${CASE} fail "nope.bipo"
  [=[need motion-edit
     motion-edit --model $DATA/parity/trans.safetensors --as tokens --inpaint nope.bipo -o $TMP/out.bipo]=])
bipo_app_test(edit/no_default_model COMMAND ${CASE} fail "no default model '"
  [=[need motion-edit
     BIPO_MODELS_DIR=$TMP/none motion-edit --inpaint --text 'a man walks' nope.bipo -o $TMP/out.bipo]=])
bipo_app_test(edit/unknown_part COMMAND ${CASE} fail "unknown body part 'Tail'"
  [=[need motion-edit motion-generate
     motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy --as tokens -o $TMP/g.bipo
     motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --inpaint --parts L_Arm,Tail -o $TMP/out.bipo]=])
bipo_app_test(edit/window_outside COMMAND ${CASE} fail "frame window 100:300 is empty or outside the motion's 200 frames"
  [=[need motion-edit motion-generate
     motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy --as tokens -o $TMP/g.bipo
     motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --frames 100:300 --as tokens -o $TMP/out.bipo]=])
bipo_app_test(edit/happy COMMAND ${CASE} ok [=[
  need motion-edit motion-generate
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy --as tokens -o $TMP/g.bipo
  motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --inpaint --seed 1 --as tokens -o $TMP/i.bipo
  motion-info $TMP/i.bipo | grep -E 'cond0001 +tokens +int32 +\(6, 29\) .*edits 1'
  motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --frames 8:40,60:100 --parts L_Arm,R_Arm --as tokens -o $TMP/p.bipo
  motion-info --json $TMP/p.bipo | grep -F '"edits":[{"frames":[8,40],"parts":["L_Arm","R_Arm"]}'
  motion-edit $TMP/g.bipo --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --prefix --allow-length-change --as tokens -o $TMP/x.bipo
]=])

# With the tiny model ($TINY, made by the tiny_bipo fixture). in.npy: a synthetic walk's features.
set(EDIT_IN [=[motion-synth --family walk --seconds 4.95 --seed 1 -o - | motion-features -o $TMP/in.npy
  T=$(motion-info $TMP/in.npy | sed -nE 's/.* features +float32 +\(([0-9]+), 263\).*/\1/p')
  test -n "$T"
  S=$(stat -c %s $TMP/in.npy)
  H=$((S - T * 1052))
  M="--model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok"
]=])
# Features in, features out: outside 40:80 the bytes are the input's, inside they are not.
bipo_tiny_test(edit/tiny_features_keep_outside_frames ok "${EDIT_IN}" [=[
  motion-edit $TMP/in.npy $M --frames 40:80 --text 'a person jumps' --seed 2 -o $TMP/e.npy
  test "$(stat -c %s $TMP/e.npy)" -eq "$S"
  cmp -n $((H + 40 * 1052)) $TMP/in.npy $TMP/e.npy
  cmp -i $((H + 80 * 1052)) $TMP/in.npy $TMP/e.npy
  cmp -s -i $((H + 40 * 1052)) -n $((40 * 1052)) $TMP/in.npy $TMP/e.npy && exit 1 || true
  motion-info --json $TMP/e.npy
  # --outpaint on 99 frames (24 tokens): frames 24:72 are kept, the end window also covers 96:99.
  test "$T" -eq 99
  motion-edit $TMP/in.npy $M --outpaint --text 'a person jumps' --seed 2 -o $TMP/o.npy
  test "$(stat -c %s $TMP/o.npy)" -eq "$S"
  cmp -i $((H + 24 * 1052)) -n $((48 * 1052)) $TMP/in.npy $TMP/o.npy
  cmp -s -i $((H + 96 * 1052)) $TMP/in.npy $TMP/o.npy && exit 1 || true
  motion-edit $TMP/in.npy $M --frames 40:80 --parts L_Arm,R_Arm --text 'a person waves' --seed 2 -o $TMP/p.bipo
  motion-info --json $TMP/p.bipo | grep -F '"edits":[{"frames":[40,80],"parts":["L_Arm","R_Arm"]}'
  motion-edit $TMP/in.npy $M --frames 40:80 --parts L_Arm,R_Arm --text 'a person waves' --seed 2 -o $TMP/q.bipo
  cmp $TMP/p.bipo $TMP/q.bipo
]=])
# Tokens in: features out by default (what motion-render reads), tokens with --as tokens.
bipo_tiny_test(edit/tiny_tokens_in ok "${EDIT_IN}" [=[
  motion-tokenize $TMP/in.npy -m $TINY/tiny.tok -o $TMP/t.bipo
  motion-edit $TMP/t.bipo $M --inpaint --text 'a person jumps' -o $TMP/f.bipo
  motion-info $TMP/f.bipo | grep -E "features +float32 +\($((T / 4 * 4)), 263\) .*edits 1"
  motion-edit $TMP/t.bipo $M --inpaint --text 'a person jumps' --as tokens | motion-detokenize -m $TINY/tiny.tok | motion-info - | grep -E 'features +float32'
  motion-edit $TMP/in.npy $M --suffix --text 'a person jumps' --as joints -o $TMP/j.npy
  motion-info $TMP/j.npy | grep -E "joints +float32 +\($T, 22, 3\)"
  motion-synth --family jog --seconds 3 --seed 2 -o $TMP/w.npy
  motion-edit $TMP/w.npy $M --inpaint --text 'a person jumps' | motion-info - | grep -E 'features +float32 +\([0-9]+, 263\) .*edits 1'
]=])
bipo_tiny_test(edit/tiny_other_tokenizer fail "the tokens were made by tokenizer 600b3856180385bb, this model is" "${EDIT_IN}" [=[
  motion-tokenize $TMP/in.npy -m $BIPO_SOURCE_DIR/tests/data/versioning/tokenizer_v1.safetensors -o $TMP/t.bipo
  motion-edit $TMP/t.bipo $M --inpaint --text 'a person jumps' -o $TMP/out.bipo
]=])
bipo_tiny_test(edit/tiny_window_outside fail "frame window 60:300 is empty or outside the motion's" "${EDIT_IN}" [=[
  motion-edit $TMP/in.npy $M --frames 60:300 --text 'a person jumps' -o $TMP/out.bipo
]=])
bipo_tiny_test(edit/tiny_long_text fail "prompt text is too long (1001 characters, at most 1000)" "${EDIT_IN}" [=[
  motion-edit $TMP/in.npy $M --inpaint --text "$(head -c 1001 /dev/zero | tr '\0' a)" -o $TMP/out.bipo
]=])
bipo_tiny_test(edit/tiny_empty_text fail "empty prompt text" "${EDIT_IN}" [=[
  motion-edit $TMP/in.npy $M --inpaint --text ' ' -o $TMP/out.bipo
]=])
# The issue's pipe with the shipped-defaults layout and no flags.
bipo_tiny_test(edit/tiny_defaults_pipe_into_render ok "${EDIT_IN}" [=[
  need motion-render
  export BIPO_MODELS_DIR=$TINY/models
  motion-tokenize $TMP/in.npy | motion-edit --inpaint --text 'a person jumps' | motion-render -o $TMP/edit.png
  test -s $TMP/edit.png
]=])
bipo_tiny_test(edit/tiny_bvh_edit_bvh_pipeline ok [=[
  command -v motion-export >/dev/null && command -v motion-import >/dev/null || { echo "SKIPPED: no motion-export/import"; exit 77; }
  export BIPO_MODELS_DIR=$TINY/models
  motion-synth --family walk --seconds 4 --seed 1 -o - | motion-export - -o $TMP/in.bvh
  $BIPO_SOURCE_DIR/pipelines/bvh_edit_bvh.sh $TMP/in.bvh $TMP/out.bvh --inpaint --text 'a person jumps'
  head -1 $TMP/out.bvh | grep -F HIERARCHY
]=])
