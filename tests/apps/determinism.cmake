# Determinism: the same seed and input give the same bytes, whatever the BLAS thread count and
# the torch thread count (docs/generation.md). Another seed gives other bytes.
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
bipo_app_test(determinism/threads COMMAND ${CASE} ok [=[
  need motion-generate motion-edit motion-tokenize motion-synth motion-features
  for t in 1 2
  do
    OPENBLAS_NUM_THREADS=$t motion-generate --text "a person walks forward" --text "a person jumps" --seed 5 --threads 1 -o $TMP/blas$t.bipo
    OPENBLAS_NUM_THREADS=1 motion-generate --text "a person walks forward" --text "a person jumps" --seed 5 --threads $t -o $TMP/torch$t.bipo
  done
  cmp $TMP/blas1.bipo $TMP/blas2.bipo
  cmp $TMP/torch1.bipo $TMP/torch2.bipo
  cmp $TMP/blas1.bipo $TMP/torch1.bipo
  motion-generate --text "a person walks forward" --text "a person jumps" --seed 6 -o $TMP/other.bipo
  cmp -s $TMP/blas1.bipo $TMP/other.bipo && exit 1 || true
  motion-synth --family walk --seconds 6 --seed 2 | motion-features -o $TMP/walk.bipo
  for t in 1 2
  do
    OPENBLAS_NUM_THREADS=$t motion-tokenize $TMP/walk.bipo --threads $t -o $TMP/tok$t.bipo
    OPENBLAS_NUM_THREADS=$t motion-edit $TMP/tok$t.bipo --inpaint --text "a person jumps" --seed 3 --threads $t -o $TMP/edit$t.bipo
  done
  cmp $TMP/tok1.bipo $TMP/tok2.bipo
  cmp $TMP/edit1.bipo $TMP/edit2.bipo
]=])
