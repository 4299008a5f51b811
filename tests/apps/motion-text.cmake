# CTest cases of motion-text and motion-train-text. (No ';' in commands: CMake splits lists there.)
set(TEXT_TMP ${PROJECT_BINARY_DIR}/tmp/app_text)
file(MAKE_DIRECTORY ${TEXT_TMP})
# In a build without LibTorch the scripts skip (exit 77): motion-text and motion-train-text are not built.
set(TEXT_NEED "command -v motion-text >/dev/null || exit 77")
set(TRAIN_TEXT_NEED "command -v motion-train-text >/dev/null || exit 77")
set(CLIP_VOCAB "\${BIPO_TEST_DATA:-\$BIPO_TEST_DATA_DEFAULT}/clip/bpe_simple_vocab_16e6.txt.gz")
bipo_app_test(text/help COMMAND motion-text --help PASS_REGEX "--text-encoder.*--clip-vocab")
bipo_app_test(text/bad_spec COMMAND sh -c "${TEXT_NEED} && motion-text --text-encoder bert:x hello || echo failed-ok"
  PASS_REGEX "motion-text: error: text encoder 'bert:x': unknown text encoder kind 'bert' \\(expected clip:PATH, clip-state:PATH, builtin or builtin:PATH\\)\nfailed-ok")
bipo_app_test(text/missing_weights COMMAND sh -c
  "${TEXT_NEED} && motion-text --text-encoder builtin:${TEXT_TMP}/none.safetensors hello || echo failed-ok"
  PASS_REGEX "motion-text: error: .*no weights file '.*none.safetensors'.*\nfailed-ok")
bipo_app_test(text/tokens_need_vocab COMMAND sh -c "${TEXT_NEED} && motion-text --tokens hello || echo failed-ok"
  PASS_REGEX "motion-text: error: --tokens needs --clip-vocab.*\nfailed-ok")
bipo_app_test(text/bad_device COMMAND sh -c
  "${TEXT_NEED} && motion-text --text-encoder clip-state:${CMAKE_CURRENT_LIST_FILE} --device gpu7 hello || echo failed-ok"
  PASS_REGEX "motion-text: error: .*bad device 'gpu7'.*\nfailed-ok")
# Token ids from arguments and from stdin lines (the same ids as clip.tokenize).
bipo_app_test(text/tokens COMMAND sh -c
  "${TEXT_NEED} && test -f ${CLIP_VOCAB} || exit 77 && motion-text --tokens --clip-vocab ${CLIP_VOCAB} 'A person WALKS.' && printf 'it\\047s\\n' | motion-text --tokens --clip-vocab ${CLIP_VOCAB}"
  PASS_REGEX "^49406 320 2533 8192 269 49407 0 0 .* 0\n49406 585 568 49407 0 .* 0\n$")

bipo_app_test(train_text/help COMMAND motion-train-text --help PASS_REGEX "--data.*--epochs")
bipo_app_test(train_text/needs_data COMMAND sh -c "${TRAIN_TEXT_NEED} && motion-train-text -o ${TEXT_TMP}/x.safetensors || echo failed-ok"
  PASS_REGEX "--data is required.*failed-ok")
# Happy path: train one tiny epoch on a small synthetic dataset, then encode with the result.
bipo_app_test(train_text/tiny COMMAND sh -c
  "${TRAIN_TEXT_NEED} && ${TEXT_NEED} && command -v motion-synth >/dev/null || exit 77 && rm -rf ${TEXT_TMP}/ds && motion-synth --small -q -o ${TEXT_TMP}/ds && motion-train-text -q --data ${TEXT_TMP}/ds -o ${TEXT_TMP}/b.safetensors --epochs 1 --embed 8 --hidden 8 --motion-hidden 8 --batch-size 8 && motion-text --text-encoder builtin:${TEXT_TMP}/b.safetensors 'a person walks forward' 'zzyzx' -o ${TEXT_TMP}/e.npy 2>&1 && head -c 80 ${TEXT_TMP}/e.npy | tr -d '\\000'"
  PASS_REGEX "test retrieval: n [0-9]+ top1 .*unknown word\\(s\\) 'zzyzx'.*'shape': \\(2, 512\\)")
# The shipped built-in encoder (models/builtin_text.safetensors) from stdin, with the text cache.
bipo_app_test(text/builtin_default COMMAND sh -c
  "${TEXT_NEED} && rm -rf ${TEXT_TMP}/cache && mkdir -p ${TEXT_TMP}/cache && printf 'a person walks forward\\na person jogs to the left\\n' | motion-text --cache ${TEXT_TMP}/cache -o ${TEXT_TMP}/b.npy && ls ${TEXT_TMP}/cache && head -c 80 ${TEXT_TMP}/b.npy | tr -d '\\000'"
  PASS_REGEX "text_cache_builtin-[0-9a-f]+\\.bin\n.*'shape': \\(2, 512\\)")
