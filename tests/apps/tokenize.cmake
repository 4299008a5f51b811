# motion-tokenize / motion-detokenize. The model is the committed tiny version-1 tokenizer.
set(TOK_MODEL ${PROJECT_SOURCE_DIR}/tests/data/versioning/tokenizer_v1.safetensors)
set(TOK_CLIP "\${BIPO_TEST_DATA:-\$BIPO_TEST_DATA_DEFAULT}/humanml3d-samples/new_joint_vecs/012314.npy")
# In a build without LibTorch the scripts skip (exit 77): the tokenizer tools are not built.
set(TOK_TOOLS "command -v motion-tokenize >/dev/null && command -v motion-detokenize >/dev/null && command -v motion-import-vq >/dev/null || exit 77")
set(TOK_NEED "${TOK_TOOLS} && test -f ${TOK_CLIP} || exit 77")

bipo_app_test(tokenize_help COMMAND motion-tokenize --help PASS_REGEX "Turns motion into part token")
bipo_app_test(detokenize_help COMMAND motion-detokenize --help PASS_REGEX "back into motion features")
bipo_app_test(tokenize_missing_input COMMAND motion-tokenize nonexistent.npy -m ${TOK_MODEL}
  PASS_REGEX "motion-tokenize: error: .*nonexistent.npy")
# Without -m the shipped tokenizer (models/tokenizer.tok, or under $BIPO_MODELS_DIR) is used.
bipo_app_test(tokenize_default_model_missing COMMAND sh -c "${TOK_TOOLS} && BIPO_MODELS_DIR=/nonexistent motion-tokenize x.npy"
  PASS_REGEX "motion-tokenize: error: no default tokenizer '/nonexistent/tokenizer.tok' \\(set BIPO_MODELS_DIR or give -m FILE.tok\\)")
bipo_app_test(detokenize_default_model_missing COMMAND sh -c "${TOK_TOOLS} && BIPO_MODELS_DIR=/nonexistent motion-detokenize x.bipo"
  PASS_REGEX "motion-detokenize: error: no default tokenizer '/nonexistent/tokenizer.tok'")
bipo_app_test(tokenize_bad_device COMMAND motion-tokenize x.npy -m ${TOK_MODEL} --device tpu
  PASS_REGEX "bad device 'tpu' \\(expected cpu, cuda, cuda:N or auto\\)")
bipo_app_test(tokenize_bad_model COMMAND motion-tokenize x.npy -m ${PROJECT_SOURCE_DIR}/CMakeLists.txt
  PASS_REGEX "loading tokenizer '.*CMakeLists.txt'")
bipo_app_test(tokenize_detokenize_pipe COMMAND sh -c
  "${TOK_NEED} && motion-tokenize ${TOK_CLIP} -m ${TOK_MODEL} | motion-detokenize -m ${TOK_MODEL} -o tok_pipe.npy && head -c 80 tok_pipe.npy"
  PASS_REGEX "'shape': \\(168, 263\\)")
bipo_app_test(detokenize_refuses_features COMMAND sh -c
  "${TOK_NEED} && motion-detokenize ${TOK_CLIP} -m ${TOK_MODEL}"
  PASS_REGEX "motion-detokenize: error: .*expected a tokens record, got features")

# Import the official parity checkpoint (a second tokenizer), then check that tokens from one
# tokenizer are refused by the other.
set(TOK_PARITY "\${BIPO_TEST_DATA:-\$BIPO_TEST_DATA_DEFAULT}/parity")
set(TOK_SAMPLES "\${BIPO_TEST_DATA:-\$BIPO_TEST_DATA_DEFAULT}/humanml3d-samples")
bipo_app_test(import_vq_parity COMMAND sh -c
  "${TOK_TOOLS} && test -f ${TOK_PARITY}/vq.pth || exit 77 && motion-import-vq ${TOK_PARITY}/vq.pth --config ${TOK_PARITY}/config.json --mean ${TOK_SAMPLES}/Mean.npy --std ${TOK_SAMPLES}/Std.npy -o imported_parity.tok"
  PASS_REGEX "imported_parity.tok: tokenizer [0-9a-f]+")
bipo_app_test(import_vq_bad_config COMMAND sh -c
  "${TOK_TOOLS} && test -f ${TOK_PARITY}/vq.pth || exit 77 && motion-import-vq ${TOK_PARITY}/vq.pth --mean ${TOK_SAMPLES}/Mean.npy --std ${TOK_SAMPLES}/Std.npy -o x.tok"
  PASS_REGEX "state_dict does not match the model.*wrong shapes")
bipo_app_test(detokenize_refuses_other_tokenizer COMMAND sh -c
  "${TOK_NEED} && motion-import-vq ${TOK_PARITY}/vq.pth --config ${TOK_PARITY}/config.json --mean ${TOK_SAMPLES}/Mean.npy --std ${TOK_SAMPLES}/Std.npy -o other.tok 2>/dev/null && motion-tokenize ${TOK_CLIP} -m ${TOK_MODEL} | motion-detokenize -m other.tok"
  PASS_REGEX "record 0 .*the tokens were made by tokenizer 600b3856180385bb, this model is")

# The end-to-end pipe of the issue: tokenize | detokenize | render (PNG filmstrip: fast).
bipo_app_test(tokenize_detokenize_render COMMAND sh -c
  "${TOK_NEED} && motion-tokenize ${TOK_CLIP} -m ${TOK_MODEL} | motion-detokenize -m ${TOK_MODEL} | motion-render - -o tok_render.png && test -s tok_render.png && echo RENDERED"
  PASS_REGEX "RENDERED")
