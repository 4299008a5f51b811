# motion-eval: --help, missing and bad flags, a missing dataset, the Real motion row (markdown
# and JSON) on a tiny dataset written by the bipo_tests fixture case, and the unfinished tasks.
bipo_app_test(motion-eval-help COMMAND motion-eval --help PASS_REGEX "Table 1 layout")
bipo_app_test(motion-eval-missing-data COMMAND motion-eval --evaluator x --glove y
  PASS_REGEX "--data is required")
bipo_app_test(motion-eval-bad-mm COMMAND motion-eval --data d --evaluator x --glove y --mm maybe
  PASS_REGEX "--mm: maybe not in")
bipo_app_test(motion-eval-bad-repeats COMMAND motion-eval --data d --evaluator x --glove y --repeats 0
  PASS_REGEX "--repeats")

set(_ev_dir ${PROJECT_BINARY_DIR}/tmp/motion_eval_app)
set(_ev_common --data ${_ev_dir}/data --glove ${PROJECT_SOURCE_DIR}/tests/data/word_vectors
  --glove-prefix txt --batch-size 8 --diversity-times 10 --repeats 2 --seed 5)
set(_ev_args ${_ev_common} --evaluator ${_ev_dir}/evaluator.safetensors)
if(TARGET bipo_tests)
  add_test(NAME app/motion-eval-fixture COMMAND bipo_tests "write the motion-eval app test dataset")
  set_tests_properties(app/motion-eval-fixture PROPERTIES FIXTURES_SETUP motion_eval_data)
  bipo_app_test(motion-eval-real-row COMMAND motion-eval ${_ev_args} --real-only
    PASS_REGEX "\\| Methods \\| R-Precision Top-1[^\n]*\n\\|---[^\n]*\n\\| Real motion \\| 0\\.[0-9][0-9][0-9]±")
  bipo_app_test(motion-eval-real-json COMMAND motion-eval ${_ev_args} --real-only --json
    PASS_REGEX "\"method\": \"Real motion\"")
  bipo_app_test(motion-eval-missing-evaluator COMMAND motion-eval ${_ev_common} --real-only
    --evaluator ${_ev_dir}/nope.safetensors
    PASS_REGEX "motion-eval: error: loading evaluator '.*nope.safetensors'")
  bipo_app_test(motion-eval-missing-split COMMAND motion-eval ${_ev_args} --real-only --split nosuch
    PASS_REGEX "nosuch.txt': cannot open the split file")
  bipo_app_test(motion-eval-t2m-unfinished COMMAND motion-eval ${_ev_args}
    PASS_REGEX "task 't2m' needs the tokenizer and the BiPO transformer")
  foreach(t real-row real-json missing-evaluator missing-split t2m-unfinished)
    set_tests_properties(app/motion-eval-${t} PROPERTIES FIXTURES_REQUIRED motion_eval_data)
  endforeach()
endif()
