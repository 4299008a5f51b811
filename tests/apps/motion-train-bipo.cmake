# motion-train-bipo: dataset input tokenized once (cached), the tokenizer recorded in the model,
# validation with best/last, exact resume, and its errors. Uses the tiny_bipo fixture ($TINY).
include(${CMAKE_CURRENT_LIST_DIR}/tiny_bipo.cmake)
if(TARGET motion-train-bipo AND TARGET motion-train-vq AND TARGET motion-generate)
  set(_tb "motion-train-bipo \"$TINY/data\" --split train --tokenizer \"$TINY/tiny.tok\" --batch 4 --embed-dim 16 --layers 1 --heads 2 --eval-every 2 --save-every 2 --val-split test --val-items 4 --threads 1 --seed 3")
  # Folder input: tokens cached in the run folder, a second run reads the cache, validation keeps
  # best.safetensors, and the model finds its tokenizer through the recorded tokenizer_file.
  bipo_app_test(train_bipo/dataset_input COMMAND sh -ec "
    d=\"$TINY/tb_data\" && rm -rf \"$d\" && mkdir -p \"$d\"
    ${_tb} --iters 4 -o \"$d/m.safetensors\" 2> \"$d/err1\"
    grep -q 'cached the tokens' \"$d/err1\"
    ls \"$d/m.safetensors.run\"/tokens-*.bipo > /dev/null
    test -f \"$d/m.safetensors.run/best.safetensors\" && test -f \"$d/m.safetensors.run/loss.png\"
    grep -q '^iteration,lr,loss,loss_ar,loss_bi,val_loss' \"$d/m.safetensors.run/log.csv\"
    grep -q 'tokenizer_file' \"$d/m.safetensors\"
    ${_tb} --iters 4 -o \"$d/m2.safetensors\" --run \"$d/m.safetensors.run\" 2> \"$d/err2\"
    grep -q 'using the cached tokens' \"$d/err2\"
    motion-generate --model \"$d/m.safetensors\" --text 'a person walks' --length 16 --seed 1 -o \"$d/g.npy\"
    motion-info \"$d/g.npy\"
    " PASS_REGEX "16 x 263|\\[16, 263\\]|16, 263")
  set_tests_properties(app/train_bipo/dataset_input PROPERTIES FIXTURES_REQUIRED tiny_bipo)
  set_property(TEST app/train_bipo/dataset_input APPEND PROPERTY ENVIRONMENT "TINY=${TINY_BIPO_DIR}")

  # Exact resume: 4 iterations straight = 2 iterations, then --resume --iters 4 (same bytes).
  bipo_app_test(train_bipo/exact_resume COMMAND sh -ec "
    d=\"$TINY/tb_resume\" && rm -rf \"$d\" && mkdir -p \"$d\"
    ${_tb} --iters 4 -o \"$d/a.safetensors\" --run \"$d/ra\" --cache-dir \"$d/cache\" 2> /dev/null
    ${_tb} -o \"$d/b.safetensors\" --run \"$d/rb\" --cache-dir \"$d/cache\" --iters 2 2> /dev/null
    ${_tb} -o \"$d/b.safetensors\" --run \"$d/rb\" --cache-dir \"$d/cache\" --resume --iters 4 2> \"$d/err\"
    grep -q 'resuming' \"$d/err\"
    cmp \"$d/ra/last.safetensors\" \"$d/rb/last.safetensors\"
    echo resume-identical
    " PASS_REGEX "resume-identical")
  set_tests_properties(app/train_bipo/exact_resume PROPERTIES FIXTURES_REQUIRED tiny_bipo)
  set_property(TEST app/train_bipo/exact_resume APPEND PROPERTY ENVIRONMENT "TINY=${TINY_BIPO_DIR}")

  bipo_app_test(train_bipo/features_need_tokenizer COMMAND sh -c
    "motion-train-bipo \"$TINY/data\" -o \"$TINY/tb_x.safetensors\" --iters 1 2>&1 || true"
    PASS_REGEX "feature records need --tokenizer")
  set_tests_properties(app/train_bipo/features_need_tokenizer PROPERTIES FIXTURES_REQUIRED tiny_bipo)
  set_property(TEST app/train_bipo/features_need_tokenizer APPEND PROPERTY ENVIRONMENT "TINY=${TINY_BIPO_DIR}")

  bipo_app_test(train_bipo/resume_without_run COMMAND sh -c
    "motion-train-bipo \"$TINY/train.bipo\" -o \"$TINY/tb_none.safetensors\" --run \"$TINY/tb_no_run\" --resume 2>&1 || true"
    PASS_REGEX "--resume: .*last.safetensors.* is missing")
  set_tests_properties(app/train_bipo/resume_without_run PROPERTIES FIXTURES_REQUIRED tiny_bipo)
  set_property(TEST app/train_bipo/resume_without_run APPEND PROPERTY ENVIRONMENT "TINY=${TINY_BIPO_DIR}")
endif()
