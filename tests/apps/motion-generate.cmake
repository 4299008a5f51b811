include(${CMAKE_CURRENT_LIST_DIR}/tiny_bipo.cmake)
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
set(PAR [=[$DATA/parity]=])
bipo_app_test(generate/help COMMAND motion-generate --help PASS_REGEX "Example:\n  motion-generate ")
bipo_app_test(generate/no_default_model COMMAND ${CASE} fail "no default model '"
  [=[need motion-generate
     BIPO_MODELS_DIR=$TMP/none motion-generate --text 'a man walks' -o $TMP/out.bipo]=])
bipo_app_test(generate/bad_top_k COMMAND ${CASE} fail "--top-k"
  [=[need motion-generate
     motion-generate --model $DATA/parity/trans.safetensors --text 'a man walks' --top-k 600 -o $TMP/out.bipo]=])
bipo_app_test(generate/empty_text COMMAND ${CASE} fail "motion-generate: error: empty prompt text"
  [=[need motion-generate
     motion-generate --model $DATA/parity/trans.safetensors --text '  ' -o $TMP/out.bipo]=])
bipo_app_test(generate/bad_condition COMMAND ${CASE} fail "conditions are 263-dim, the model expects 512"
  [=[need motion-generate
     motion-generate --model $DATA/parity/trans.safetensors --as tokens --condition $DATA/parity/vq_input.npy -o $TMP/out.bipo]=])
# The parity transformer has no tokenizer: features need one.
bipo_app_test(generate/features_need_tokenizer COMMAND ${CASE} fail "no tokenizer found beside the model (give --tokenizer FILE.tok)"
  [=[need motion-generate
     motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy -o $TMP/out.bipo]=])
# Greedy decoding of the parity conditions gives the official lengths 50 and 29 (tokens (6, L)).
bipo_app_test(generate/greedy_parity COMMAND ${CASE} ok [=[
  need motion-generate
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --greedy --as tokens -o $TMP/g.bipo
  motion-info $TMP/g.bipo | grep -E 'cond0000 +tokens +int32 +\(6, 50\)'
  motion-info $TMP/g.bipo | grep -E 'cond0001 +tokens +int32 +\(6, 29\)'
]=])
bipo_app_test(generate/seeded_is_deterministic COMMAND ${CASE} ok [=[
  need motion-generate
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --as tokens --samples 2 --seed 7 --top-k 20 --length 40 -o $TMP/a.bipo
  motion-generate --model $DATA/parity/trans.safetensors --condition $DATA/parity/clip2.npy --as tokens --samples 2 --seed 7 --top-k 20 --length 40 -o $TMP/b.bipo
  cmp $TMP/a.bipo $TMP/b.bipo
  motion-info $TMP/a.bipo | grep -E 'cond0001_1 +tokens +int32 +\(6, 10\)'
]=])

# With the tiny model ($TINY, made by the tiny_bipo fixture).
# Features by default: 4 L frames of 263 dims, L the token length of the same draw.
bipo_tiny_test(generate/tiny_features_are_4L ok [=[
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a person walks forward' --seed 3 -o $TMP/f.bipo
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a person walks forward' --seed 3 --as tokens -o $TMP/t.bipo
  L=$(motion-info $TMP/t.bipo | sed -nE 's/.*gen0000 +tokens +int32 +\(6, ([0-9]+)\).*/\1/p')
  test -n "$L"
  motion-info $TMP/f.bipo | grep -E "gen0000 +features +float32 +\($((4 * L)), 263\)"
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a person walks forward' --seed 3 --length 40 --as joints -o $TMP/j.npy
  motion-info $TMP/j.npy | grep -E 'joints +float32 +\(40, 22, 3\)'
]=])
bipo_tiny_test(generate/tiny_same_seed_same_bytes ok [=[
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a person jogs' --samples 2 --seed 5 -o $TMP/a.bipo
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a person jogs' --samples 2 --seed 5 -o $TMP/b.bipo
  cmp $TMP/a.bipo $TMP/b.bipo
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a person jogs' --samples 2 --seed 6 -o $TMP/c.bipo
  cmp -s $TMP/a.bipo $TMP/c.bipo && exit 1 || true
]=])
# Token records carry the tokenizer hash: the tokenizer detokenizes them, another one refuses them.
bipo_tiny_test(generate/tiny_tokens_carry_tokenizer ok [=[
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a person waves' --length 20 --as tokens -o $TMP/t.bipo
  motion-detokenize $TMP/t.bipo -m $TINY/tiny.tok | motion-info - | grep -E 'features +float32 +\(20, 263\)'
  motion-detokenize $TMP/t.bipo -m $BIPO_SOURCE_DIR/tests/data/versioning/tokenizer_v1.safetensors -o $TMP/x.bipo 2>$TMP/err && exit 1 || true
  grep -F 'this model is 600b3856180385bb' $TMP/err
]=])
# The shipped-defaults layout: no flags but the text, piped into motion-render.
bipo_tiny_test(generate/tiny_defaults_pipe_into_render ok [=[
  need motion-render
  BIPO_MODELS_DIR=$TINY/models motion-generate --text 'a person waves with the left hand' | motion-render -o $TMP/wave.png
  test -s $TMP/wave.png
]=])
bipo_tiny_test(generate/tiny_text_to_bvh_pipeline ok [=[
  need motion-export
  BIPO_MODELS_DIR=$TINY/models $BIPO_SOURCE_DIR/pipelines/text_to_bvh.sh 'a person walks forward' $TMP/walk.bvh 3
  head -1 $TMP/walk.bvh | grep -F HIERARCHY
]=])
# --text-encoder clip:PATH and --clip-vocab reach the CLIP loader, which checks the archive against
# the vocabulary (the fixture tower has 1000 tokens: it is not a real CLIP).
bipo_tiny_test(generate/tiny_clip_encoder_reaches_loader fail "has a 1000-token vocabulary, the CLIP tokenizer needs 49408" [=[
  motion-generate --model $TINY/bipo.safetensors --tokenizer $TINY/tiny.tok --text 'a man walks' --text-encoder clip:$DATA/fixtures/clip_text_tower/clip_text_tiny_jit.pt --clip-vocab $DATA/clip/bpe_simple_vocab_16e6.txt.gz -o $TMP/out.bipo
]=])
