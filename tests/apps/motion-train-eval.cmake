# motion-train-eval: --help, a missing flag, a bad value, and a tiny training run whose output
# motion-eval then reads without --glove (learned word vectors stored in the evaluator).
bipo_app_test(motion-train-eval-help COMMAND motion-train-eval --help PASS_REGEX "contrastive")
bipo_app_test(motion-train-eval-missing-output COMMAND motion-train-eval --data d
  PASS_REGEX "--output is required")
bipo_app_test(motion-train-eval-bad-size COMMAND motion-train-eval --data d -o x --size huge
  PASS_REGEX "--size: huge not in")
bipo_app_test(motion-train-eval-missing-data COMMAND motion-train-eval --data /nonexistent -o x.safetensors
  PASS_REGEX "motion-train-eval: error: .*/nonexistent/Mean.npy")
if(TARGET bipo_tests)
  set(_tr_dir ${PROJECT_BINARY_DIR}/tmp/motion_eval_app)
  bipo_app_test(motion-train-eval-tiny COMMAND motion-train-eval --data ${_tr_dir}/data --split test
    -o ${_tr_dir}/trained.safetensors --size small --word-dim 16 --decomp-iters 4 --match-iters 4
    --decomp-batch 8 --batch-size 8 --log-every 2
    PASS_REGEX "motion-train-eval: wrote '.*trained.safetensors'")
  set_tests_properties(app/motion-train-eval-tiny PROPERTIES FIXTURES_REQUIRED motion_eval_data
    FIXTURES_SETUP trained_evaluator)
  bipo_app_test(motion-eval-trained-evaluator COMMAND motion-eval --data ${_tr_dir}/data
    --evaluator ${_tr_dir}/trained.safetensors --batch-size 8 --diversity-times 10 --repeats 1
    --real-only PASS_REGEX "\\| Real motion \\|")
  set_tests_properties(app/motion-eval-trained-evaluator PROPERTIES
    FIXTURES_REQUIRED "motion_eval_data;trained_evaluator")
endif()
