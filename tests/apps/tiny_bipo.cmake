include_guard(GLOBAL)
# A tiny BiPO model made by the tools themselves (seconds), shared by the motion-generate and
# motion-edit cases through the CTest fixture "tiny_bipo". $TINY holds
#   data/                    motion-synth --small (the 8 test clips train the transformer)
#   tiny.tok                 a 512-code tokenizer (motion-train-vq, 2 iterations)
#   bipo.safetensors         a 1-layer transformer trained 2 steps on its tokens (builtin text)
#   models/                  bipo.safetensors + tokenizer.tok + builtin_text.safetensors, for
#                            BIPO_MODELS_DIR=$TINY/models (the shipped-defaults layout)
set(TINY_BIPO_DIR ${PROJECT_BINARY_DIR}/tmp/tiny_bipo)
if(TARGET motion-train-bipo AND TARGET motion-train-vq)
  bipo_app_test(tiny_bipo/setup COMMAND sh -ec [=[
    rm -rf "$TINY" && mkdir -p "$TINY/models"
    motion-synth --small -q -o "$TINY/data"
    motion-train-vq "$TINY/data" -o "$TINY/vq" --root-width 16 --width 16 --depth 1 --batch 2 --window 32 --warmup 1 --iters 1 --eval-every 5 --val-clips 1 --val-split test --seed 1 >/dev/null
    cp "$TINY/vq/last.tok" "$TINY/tiny.tok"
    motion-tokenize "$TINY/data" --split test --threads 1 -m "$TINY/tiny.tok" -o "$TINY/train.bipo"
    motion-train-bipo "$TINY/train.bipo" -o "$TINY/bipo.safetensors" --iters 2 --batch 4 --embed-dim 16 --layers 1 --heads 2 --cache-dir "$TINY" --seed 1 --log-level error
    cp "$TINY/bipo.safetensors" "$TINY/models/bipo.safetensors"
    cp "$TINY/tiny.tok" "$TINY/models/tokenizer.tok"
    cp "$BIPO_SOURCE_DIR/models/builtin_text.safetensors" "$TINY/models/"
  ]=])
  set_tests_properties(app/tiny_bipo/setup PROPERTIES FIXTURES_SETUP tiny_bipo)
  set_property(TEST app/tiny_bipo/setup APPEND PROPERTY ENVIRONMENT "TINY=${TINY_BIPO_DIR}")
endif()

# bipo_tiny_test(NAME ok SCRIPT... | NAME fail WANT SCRIPT...): an app_case.sh case that needs the
# tiny model ($TINY); the SCRIPT pieces are joined into one script.
function(bipo_tiny_test name mode)
  if(NOT TARGET motion-train-bipo OR NOT TARGET motion-train-vq)
    return()
  endif()
  set(pieces ${ARGN})
  set(want)
  if(mode STREQUAL "fail")
    list(POP_FRONT pieces want)
  endif()
  string(JOIN "\n" script ${pieces})
  if(mode STREQUAL "fail")
    bipo_app_test(${name} COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh fail "${want}" "${script}")
  else()
    bipo_app_test(${name} COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh ok "${script}")
  endif()
  set_tests_properties(app/${name} PROPERTIES FIXTURES_REQUIRED tiny_bipo)
  set_property(TEST app/${name} APPEND PROPERTY ENVIRONMENT "TINY=${TINY_BIPO_DIR}")
endfunction()
