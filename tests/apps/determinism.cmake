include(${CMAKE_CURRENT_LIST_DIR}/tiny_bipo.cmake)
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

# --batch does not change the bytes (each record samples from its own streams, and a
# record draws only at the positions that it fills itself, not at those that another record of
# its batch fills). Before the fix, 16 clips edited with --batch 5 and --batch 16 differed from
# record 5 on. Generation batches the same way.
bipo_app_test(determinism/batch COMMAND ${CASE} ok [=[
  need motion-synth motion-edit motion-generate
  export OPENBLAS_NUM_THREADS=1
  motion-synth --clips 16 -q --no-pack -o $TMP/d
  for b in 16 5 1
  do
    motion-edit $TMP/d --inpaint --seed 1 --threads 1 --batch $b --as tokens -o $TMP/edit$b.bipo
  done
  cmp $TMP/edit16.bipo $TMP/edit5.bipo
  cmp $TMP/edit16.bipo $TMP/edit1.bipo
  printf 'a person walks\na person jumps\na person waves\na person runs\na person sits down\n' >$TMP/p.txt
  motion-generate --text-file $TMP/p.txt --seed 2 --threads 1 --batch 5 -o $TMP/g5.bipo
  motion-generate --text-file $TMP/p.txt --seed 2 --threads 1 --batch 2 -o $TMP/g2.bipo
  cmp $TMP/g5.bipo $TMP/g2.bipo
]=])

# Training: 10 steps of each trainer, run twice with the same seed, input and --threads, give the
# same bytes, and the same bytes again with OPENBLAS_NUM_THREADS=2: the trainers pin their BLAS
# pool to their torch thread count (docs/apps.md "Determinism"). Another seed gives other bytes.
bipo_app_test(determinism/train_vq_text_eval COMMAND ${CASE} ok [=[
  need motion-synth motion-train-vq motion-train-text motion-train-eval
  motion-synth --small -q --no-pack -o $TMP/d
  for r in a b c s
  do
    blas=1
    seed=1
    if [ $r = c ]
    then
      blas=2
    fi
    if [ $r = s ]
    then
      seed=2
    fi
    export OPENBLAS_NUM_THREADS=$blas
    motion-train-vq $TMP/d -o $TMP/vq_$r --root-width 64 --width 64 --codes 64 --depth 1 --batch 8 --window 64 --warmup 2 --iters 8 --eval-every 10 --val-clips 1 --val-split test --seed $seed --threads 1 --log-level error
    motion-train-text -q --data $TMP/d -o $TMP/text_$r.safetensors --epochs 1 --embed 64 --hidden 64 --motion-hidden 64 --batch-size 4 --seed $seed --threads 1
    motion-train-eval --data $TMP/d --split train -o $TMP/eval_$r.safetensors --size small --word-dim 16 --decomp-iters 5 --match-iters 5 --decomp-batch 8 --batch-size 8 --seed $seed 2>/dev/null
  done
  for f in vq_%/last.tok vq_%/log.csv text_%.safetensors eval_%.safetensors
  do
    a=$TMP/$(echo $f | sed s/%/a/)
    cmp $a $TMP/$(echo $f | sed s/%/b/)
    cmp $a $TMP/$(echo $f | sed s/%/c/)
    if [ "${f%log.csv}" = "$f" ] && cmp -s $a $TMP/$(echo $f | sed s/%/s/)
    then
      echo "FAIL: $f: another seed gave the same bytes"
      exit 1
    fi
    echo "$f: the same bytes at 1 and 2 BLAS threads, other bytes with another seed"
  done
]=])
bipo_tiny_test(determinism/train_bipo ok [=[
  set -- $TINY/train.bipo --batch 8 --embed-dim 64 --layers 2 --heads 2 --iters 10 --save-every 10 --threads 1
  OPENBLAS_NUM_THREADS=1 motion-train-bipo "$@" --seed 3 --cache-dir $TMP/cache -o $TMP/a.safetensors 2>/dev/null
  OPENBLAS_NUM_THREADS=1 motion-train-bipo "$@" --seed 3 --cache-dir $TMP/cache -o $TMP/b.safetensors 2>/dev/null
  OPENBLAS_NUM_THREADS=2 motion-train-bipo "$@" --seed 3 --cache-dir $TMP/cache -o $TMP/c.safetensors 2>/dev/null
  env -u OPENBLAS_NUM_THREADS -u OMP_NUM_THREADS motion-train-bipo "$@" --seed 3 --cache-dir $TMP/cache -o $TMP/o.safetensors 2>/dev/null
  OPENBLAS_NUM_THREADS=1 motion-train-bipo "$@" --seed 4 --cache-dir $TMP/cache -o $TMP/s.safetensors 2>/dev/null
  cmp $TMP/a.safetensors $TMP/b.safetensors
  cmp $TMP/a.safetensors $TMP/c.safetensors
  cmp $TMP/a.safetensors $TMP/o.safetensors
  if cmp -s $TMP/a.safetensors $TMP/s.safetensors
  then
    echo "FAIL: another seed gave the same bytes"
    exit 1
  fi
  echo "10 steps: the same bytes at 1, 2 and the default BLAS threads, other bytes with another seed"
]=])
