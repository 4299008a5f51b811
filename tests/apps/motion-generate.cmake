set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(PAR [=[$DATA/parity]=])
bipo_app_test(generate/help COMMAND motion-generate --help PASS_REGEX "Example:\n  motion-generate ")
bipo_app_test(generate/no_model COMMAND ${CASE} fail "--model is required"
  [=[motion-generate --text 'a man walks' -o $TMP/out.bipo]=])
bipo_app_test(generate/bad_top_k COMMAND ${CASE} fail "--top-k"
  [=[motion-generate --model $DATA/parity/trans.safetensors --text 'a man walks' --top-k 600 -o $TMP/out.bipo]=])
bipo_app_test(generate/empty_text COMMAND ${CASE} fail "motion-generate: error: empty prompt text"
  [=[motion-generate --model $DATA/parity/trans.safetensors --text '  ' -o $TMP/out.bipo]=])
bipo_app_test(generate/bad_condition COMMAND ${CASE} fail "conditions are 263-dim, the model expects 512"
  [=[motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/vq_input.npy -o $TMP/out.bipo]=])
# Greedy decoding of the parity conditions gives the official lengths 50 and 29 (tokens (6, L)).
bipo_app_test(generate/greedy_parity COMMAND ${CASE} ok [=[
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy -o $TMP/g.bipo
  motion-info $TMP/g.bipo | grep -E 'cond0000 +tokens +int32 +\(6, 50\)'
  motion-info $TMP/g.bipo | grep -E 'cond0001 +tokens +int32 +\(6, 29\)'
]=])
bipo_app_test(generate/seeded_is_deterministic COMMAND ${CASE} ok [=[
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --samples 2 --seed 7 --top-k 20 --length 40 -o $TMP/a.bipo
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --samples 2 --seed 7 --top-k 20 --length 40 -o $TMP/b.bipo
  cmp $TMP/a.bipo $TMP/b.bipo
  motion-info $TMP/a.bipo | grep -E 'cond0001_1 +tokens +int32 +\(6, 10\)'
]=])
