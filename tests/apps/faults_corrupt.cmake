# Corrupt model files (docs/apps.md "Faults"): the shipped tokenizer, transformer, built-in text
# encoder and evaluator, copied into $TMP and damaged there (tests/apps/corrupt.sh): truncated,
# a header length of 2^40, shapes that claim 4.4 GB or overflow, a flipped bit in the header or the
# data, a wrong hash. Each is refused with one line that names the file, under a virtual memory
# limit that the intact file loads in and that the claimed sizes exceed: the loaders check the
# claims before they allocate. (No semicolons in the scripts: CMake would split there.)
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
# 3 GiB of address space: an intact load takes well under it (LibTorch, OpenBLAS buffers and
# thread stacks included), a claimed 4.4 GB tensor does not fit.
set(CORRUPT_PRELUDE [=[
  . $BIPO_SOURCE_DIR/tests/apps/corrupt.sh
  VLIMIT=3145728
  export OPENBLAS_NUM_THREADS=1
]=])
function(bipo_corrupt_test name script)
  bipo_app_test(${name} COMMAND ${CASE} ok "${CORRUPT_PRELUDE}${script}")
endfunction()

bipo_corrupt_test(faults/corrupt_tokenizer [=[
  need motion-synth motion-features motion-tokenize
  T=$BIPO_SOURCE_DIR/models/tokenizer.tok
  motion-synth --family walk --seconds 2 --seed 1 | motion-features -o $TMP/clip.npy
  tok() {
    motion-tokenize $TMP/clip.npy --threads 1 -m "$1" -o $TMP/out.bipo
  }
  loads tok $T
  rm $TMP/out.bipo
  n=$(st_len $T)
  head -c $(($(wc -c <$T) / 2)) $T >$TMP/c.tok
  refused "loading tokenizer '$TMP/c.tok': '$TMP/c.tok': tensor '" tok $TMP/c.tok
  grep -F "data_offsets out of range" $TMP/refused.err
  head -c 5 $T >$TMP/c.tok
  refused "not a safetensors file (shorter than 8 bytes)" tok $TMP/c.tok
  set_len $T $TMP/c.tok 1099511627776
  refused "safetensors header length 1099511627776 exceeds the file size" tok $TMP/c.tok
  edit_header $T $TMP/c.tok 's/"shape":\[263\]/"shape":[4194304,263]/'
  refused "tensor 'norm.mean': shape [4194304, 263] F32 needs 4412407808 bytes, offsets give 1052" tok $TMP/c.tok
  edit_header $T $TMP/c.tok 's/"shape":\[263\]/"shape":[4611686018427387904,4611686018427387904]/'
  refused "is too large (its byte count overflows)" tok $TMP/c.tok
  edit_header $T $TMP/c.tok 's/"hash":"[0-9a-f]*"/"hash":"0000000000000000"/'
  refused "content hash mismatch: the metadata says 0000000000000000" tok $TMP/c.tok
  flip $T $TMP/c.tok $((n + 8 + 5000))
  refused "content hash mismatch" tok $TMP/c.tok
  at=$(grep -abo '"norm.mean"' $T | head -n 1 | cut -d: -f1)
  flip $T $TMP/c.tok $((at + 2))
  refused "no tensor 'norm.mean'" tok $TMP/c.tok
  flip $T $TMP/c.tok 9
  refused "bad safetensors header JSON" tok $TMP/c.tok
]=])

# The transformer and the built-in text encoder, in a copy of the shipped-defaults layout.
bipo_corrupt_test(faults/corrupt_model [=[
  need motion-generate
  mkdir $TMP/m
  cp $BIPO_SOURCE_DIR/models/bipo.safetensors $BIPO_SOURCE_DIR/models/tokenizer.tok $BIPO_SOURCE_DIR/models/builtin_text.safetensors $TMP/m/
  M=$BIPO_SOURCE_DIR/models/bipo.safetensors
  B=$BIPO_SOURCE_DIR/models/builtin_text.safetensors
  gen() {
    BIPO_MODELS_DIR=$TMP/m motion-generate --text 'a person walks' --seed 1 --threads 1 -o $TMP/out.bipo
  }
  loads gen
  rm $TMP/out.bipo
  head -c $(($(wc -c <$M) / 2)) $M >$TMP/m/bipo.safetensors
  refused "$TMP/m/bipo.safetensors" gen
  grep -F "data_offsets out of range" $TMP/refused.err
  set_len $M $TMP/m/bipo.safetensors 1099511627776
  refused "safetensors header length 1099511627776 exceeds the file size" gen
  # The first 1-D tensor of the header, W floats (the model's width), grown to absurd sizes.
  W=$(grep -ao '"shape":\[[0-9]*\]' $M | head -n 1 | tr -dc 0-9)
  edit_header $M $TMP/m/bipo.safetensors "s/\"shape\":\\[$W\\]/\"shape\":[17179869184,$W]/"
  refused "shape [17179869184, $W] F32 needs $((17179869184 * W * 4)) bytes, offsets give $((W * 4))" gen
  edit_header $M $TMP/m/bipo.safetensors "s/\"shape\":\\[$W\\]/\"shape\":[16777216,$W]/"
  refused "shape [16777216, $W] F32 needs $((16777216 * W * 4)) bytes, offsets give $((W * 4))" gen
  edit_header $M $TMP/m/bipo.safetensors "s/\"shape\":\\[$W\\]/\"shape\":[4611686018427387904,4]/"
  refused "is too large (its byte count overflows)" gen
  edit_header $M $TMP/m/bipo.safetensors 's/"tokenizer":"[0-9a-f]*"/"tokenizer":"0000000000000000"/'
  refused "was trained on tokens of tokenizer 0000000000000000, but" gen
  edit_header $M $TMP/m/bipo.safetensors 's/"text_encoder_hash":"builtin-[0-9a-f]*"/"text_encoder_hash":"builtin-0000000000000000"/'
  refused "was trained with text encoder 'builtin' (builtin-0000000000000000), but" gen
  at=$(grep -abo '"Backbone_block_0.attn.key.bias"' $M | head -n 1 | cut -d: -f1)
  flip $M $TMP/m/bipo.safetensors $((at + 2))
  refused "state_dict does not match the model" gen
  cp $M $TMP/m/bipo.safetensors
  loads gen
  rm $TMP/out.bipo
  # The text encoder: a flipped bit anywhere changes its file hash, which the model records.
  flip $B $TMP/m/builtin_text.safetensors $(($(wc -c <$B) - 1000))
  refused "was trained with text encoder 'builtin'" gen
  set_len $B $TMP/m/builtin_text.safetensors 1099511627776
  refused "safetensors header length 1099511627776 exceeds the file size" gen
]=])

bipo_corrupt_test(faults/corrupt_evaluator [=[
  need motion-eval
  E=$BIPO_SOURCE_DIR/models/evaluator.safetensors
  # The evaluator loads before the data: an intact one gets as far as the missing dataset.
  ev() {
    motion-eval --data $TMP/nodata --evaluator "$1" --real-only --threads 1
  }
  refused "$TMP/nodata" ev $E
  head -c $(($(wc -c <$E) / 2)) $E >$TMP/c.safetensors
  refused "data_offsets out of range" ev $TMP/c.safetensors
  set_len $E $TMP/c.safetensors 1099511627776
  refused "safetensors header length 1099511627776 exceeds the file size" ev $TMP/c.safetensors
  edit_header $E $TMP/c.safetensors 's/"shape":\[768\]/"shape":[1048576,1024]/'
  refused "shape [1048576, 1024] F32 needs 4294967296 bytes, offsets give 3072" ev $TMP/c.safetensors
  edit_header $E $TMP/c.safetensors 's/"shape":\[768\]/"shape":[4611686018427387904,4]/'
  refused "is too large (its byte count overflows)" ev $TMP/c.safetensors
  at=$(grep -abo '"motion_encoder.gru.bias_hh_l0"' $E | head -n 1 | cut -d: -f1)
  flip $E $TMP/c.safetensors $((at + 2))
  refused "$TMP/c.safetensors" ev $TMP/c.safetensors
  # Not checked by the loader today: the metadata "format" tag (a file saying "bipo-evaluatos"
  # loads). See docs/apps.md "Faults".
]=])
