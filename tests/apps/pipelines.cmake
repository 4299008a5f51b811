# Smoke test of pipelines/prepare_dataset.sh on two clips (skipped without motion-render).
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
bipo_app_test(pipelines/prepare_dataset_help COMMAND ${PROJECT_SOURCE_DIR}/pipelines/prepare_dataset.sh --help
  PASS_REGEX "prepare_dataset.sh \\[-n N\\]")
bipo_app_test(pipelines/prepare_dataset_bad_args COMMAND ${CASE} fail
  "prepare_dataset.sh: error: expected DATASET and OUT, got 1 argument(s)"
  [=[$BIPO_SOURCE_DIR/pipelines/prepare_dataset.sh only_one]=])
bipo_app_test(pipelines/prepare_dataset_two_clips COMMAND ${CASE} ok [=[
  need motion-render
  $BIPO_SOURCE_DIR/pipelines/prepare_dataset.sh -n 2 --split train $DATA/humanml3d-samples $TMP/prep
  test -s $TMP/prep/features.bipo && test -s $TMP/prep/Mean.npy && test -s $TMP/prep/Std.npy
  grep -F "2 record(s)" $TMP/prep/summary.txt
  test -s $TMP/prep/preview.mp4
]=])
bipo_app_test(pipelines/prepare_dataset_no_preview COMMAND ${CASE} ok [=[
  $BIPO_SOURCE_DIR/pipelines/prepare_dataset.sh --no-preview --split train $DATA/humanml3d-samples $TMP/prep
  grep -F "2 record(s), 296 frame(s)" $TMP/prep/summary.txt
  test -s $TMP/prep/Mean.npy
]=])

# pipelines/ablation.sh end to end at a toy size: four 2-iteration runs on the whole train split
# of the small synthetic dataset (TRAIN_CLIPS=, one seed) with the shipped tokenizer, text encoder
# and evaluator, eight evaluations, one table, one plot of the validation curves.
bipo_app_test(pipelines/ablation_tiny COMMAND ${CASE} ok [=[
  need motion-synth motion-train-bipo motion-eval motion-plot
  mkdir -p $TMP/m $TMP/w
  cp $BIPO_SOURCE_DIR/models/tokenizer.tok $BIPO_SOURCE_DIR/models/builtin_text.safetensors $BIPO_SOURCE_DIR/models/evaluator.safetensors $TMP/m/
  motion-synth --small -q -o $TMP/w/synthetic
  bin=$(dirname "$(command -v motion-eval)")
  BIPO_BUILD=$(dirname "$bin") BIPO_ITERS=2 BIPO_BATCH=4 BIPO_DIM=8 BIPO_LAYERS=1 BIPO_HEADS=1 REPEATS=1 SEEDS=1 TRAIN_CLIPS= \
    EVAL_ARGS="--batch-size 4 --diversity-times 4" $BIPO_SOURCE_DIR/pipelines/ablation.sh $TMP/w $TMP/m
  for r in baseline ba po ba_po
  do
    test -s $TMP/w/ablation/bipo_${r}_s1/model.safetensors
  done
  test ! -e $TMP/m/bipo.safetensors
  test "$(od -An -tx1 -N8 $TMP/w/ablation/ablation_val.png | tr -d ' ')" = 89504e470d0a1a0a
  cat $TMP/w/ablation/ablation.md
  test "$(wc -l < $TMP/w/ablation/ablation.md)" -eq 11
  grep -c "^| Real motion |" $TMP/w/ablation/ablation.md | grep -qx 1
  for r in "baseline (part-based, unidirectional), AR only" "+ BA, AR only" "+ PO, AR + refinement" "+ BA + PO, AR + refinement"
  do
    grep -qF "| $r | 0." $TMP/w/ablation/ablation.md
  done
  # the default is the documented recipe's 300 clips, more than this list has
  if BIPO_BUILD=$(dirname "$bin") $BIPO_SOURCE_DIR/pipelines/ablation.sh $TMP/w $TMP/m 2>$TMP/err
  then exit 1
  fi
  grep -F "TRAIN_CLIPS=300: expected 1..$(grep -c . $TMP/w/synthetic/train.txt)" $TMP/err
]=])

# ablation.sh's smaller-training-set regime and training seeds, training only (RUN names): the
# subset folder has the first TRAIN_CLIPS clips of train.txt and links to the rest, and each seed
# trains its own run on it. The list is made longer than a pipe's buffer (a real dataset's is):
# the first version took its head through a pipe, which pipefail turned into a silent exit.
bipo_app_test(pipelines/ablation_subset_seeds COMMAND ${CASE} ok [=[
  need motion-synth motion-train-bipo motion-eval motion-plot
  mkdir -p $TMP/m $TMP/w
  cp $BIPO_SOURCE_DIR/models/tokenizer.tok $BIPO_SOURCE_DIR/models/builtin_text.safetensors $TMP/m/
  motion-synth --small -q -o $TMP/w/synthetic
  for i in $(seq 2000)
  do
    cat $TMP/w/synthetic/train.txt
  done > $TMP/long.txt
  mv $TMP/long.txt $TMP/w/synthetic/train.txt
  test "$(wc -c < $TMP/w/synthetic/train.txt)" -gt 200000
  bin=$(dirname "$(command -v motion-eval)")
  BIPO_BUILD=$(dirname "$bin") BIPO_ITERS=1 BIPO_BATCH=4 BIPO_DIM=8 BIPO_LAYERS=1 BIPO_HEADS=1 SEEDS="1 2" \
    TRAIN_CLIPS=10 $BIPO_SOURCE_DIR/pipelines/ablation.sh $TMP/w $TMP/m ba_po po
  head -n 10 $TMP/w/synthetic/train.txt | cmp - $TMP/w/synthetic_first10/train.txt
  test -d $TMP/w/synthetic_first10/new_joint_vecs
  for r in ba_po_s1 ba_po_s2 po_s1 po_s2
  do
    test -s $TMP/w/ablation_first10/bipo_$r/model.safetensors
  done
  test ! -e $TMP/w/ablation_first10/ablation.md
  python3 -c "import json,struct,sys
f = open(sys.argv[1], 'rb')
n = struct.unpack('<Q', f.read(8))[0]
t = json.loads(json.loads(f.read(n))['__metadata__']['train'])
assert t['train_clips'] == 10 and t['seed'] == 2, t" $TMP/w/ablation_first10/bipo_po_s2/model.safetensors
  if TRAIN_CLIPS=0 BIPO_BUILD=$(dirname "$bin") $BIPO_SOURCE_DIR/pipelines/ablation.sh $TMP/w $TMP/m po 2>$TMP/err
  then exit 1
  fi
  grep -F "TRAIN_CLIPS=0: expected 1..$(grep -c . $TMP/w/synthetic/train.txt)" $TMP/err
]=])

# pipelines/train_default.sh end to end at a toy size (every step 1-2 iterations on the small
# synthetic dataset): the four files it writes make a stack that motion-generate loads.
bipo_app_test(pipelines/train_default_tiny COMMAND ${CASE} ok [=[
  need motion-synth motion-train-text motion-train-vq motion-train-eval motion-train-bipo motion-plot motion-generate motion-info
  mkdir -p $TMP/m $TMP/w
  motion-synth --small -q -o $TMP/w/synthetic
  bin=$(dirname "$(command -v motion-synth)")
  BIPO_BUILD=$(dirname "$bin") TEXT_EPOCHS=1 VQ_ITERS=2 VQ_WARMUP=1 VQ_BATCH=8 EVAL_ITERS=2 \
    VQ_ROOT_WIDTH=16 VQ_WIDTH=8 VQROOT_WIDTH=12 VQROOT_BATCH=8 VQROOT_ITERS=2 VQROOT_WARMUP=1 VQROOT_MILESTONES=1 \
    BIPO_ITERS=2 BIPO_BATCH=4 BIPO_DIM=8 BIPO_LAYERS=1 BIPO_HEADS=1 THREADS=1 BIPO_RANKS=1 \
    $BIPO_SOURCE_DIR/pipelines/train_default.sh $TMP/w $TMP/m
  for f in builtin_text.safetensors tokenizer.tok evaluator.safetensors bipo.safetensors
  do
    test -s $TMP/m/$f
  done
  # The widths reach the tokenizer (its config, in the file's header): the six-part run's, then
  # the Root retrained at its own width with the other five kept.
  head -c 8192 $TMP/w/vq.tok | grep -aF '\"name\":\"Root\",\"width\":16}'
  head -c 8192 $TMP/m/tokenizer.tok | grep -aF '\"name\":\"Root\",\"width\":12}'
  head -c 8192 $TMP/m/tokenizer.tok | grep -aF '\"name\":\"R_Leg\",\"width\":8}'
  head -c 8192 $TMP/m/tokenizer.tok | grep -aF '\"parts\":[\"Root\"]'
  BIPO_MODELS_DIR=$TMP/m motion-generate --text "a person walks" --seed 1 | motion-info - | grep -F '"a person walks"'
]=])

# An interrupted pipelines/train_default.sh continues where it stopped: the tokenizer step is
# killed (-9, the script and the trainer) right after its first saved state, and the rerun
# resumes it (--resume) to the same tokenizer, byte for byte, as a run that was never stopped.
bipo_app_test(pipelines/train_default_resume COMMAND ${CASE} ok [=[
  need motion-synth motion-train-vq
  mkdir -p $TMP/w
  motion-synth --small -q -o $TMP/w/synthetic
  bin=$(dirname "$(command -v motion-synth)")
  export BIPO_BUILD=$(dirname "$bin") STEPS=vq VQ_ITERS=12 VQ_WARMUP=1 VQ_BATCH=4 VQ_EVAL_EVERY=1 THREADS=1
  # The same paths for both runs: the tokenizer records its data folder.
  $BIPO_SOURCE_DIR/pipelines/train_default.sh $TMP/w $TMP/m 2>$TMP/a.err
  mv $TMP/m/tokenizer.tok $TMP/ref.tok
  cmp $TMP/ref.tok $TMP/w/vq.tok  # without vqroot in STEPS the six-part tokenizer is the one
  rm $TMP/w/vq.tok
  mv $TMP/w/vq/log.csv $TMP/ref.csv
  rm -r $TMP/w/vq
  setsid $BIPO_SOURCE_DIR/pipelines/train_default.sh $TMP/w $TMP/m 2>$TMP/b1.err & pid=$!
  n=0
  until [ -f $TMP/w/vq/last.state ]
  do
    n=$((n + 1))
    if [ $n -gt 1200 ]
    then
      echo "FAIL: no saved state after 120 s"
      cat $TMP/b1.err
      exit 1
    fi
    sleep 0.1
  done
  kill -KILL -$pid
  wait $pid && exit 1 || true
  if [ -f $TMP/m/tokenizer.tok ]
  then
    echo "FAIL: the run finished before it was killed"
    exit 1
  fi
  $BIPO_SOURCE_DIR/pipelines/train_default.sh $TMP/w $TMP/m 2>$TMP/b2.err
  grep -F "train_default.sh: resuming $TMP/w/vq" $TMP/b2.err
  cmp $TMP/ref.tok $TMP/m/tokenizer.tok
  cmp $TMP/ref.csv $TMP/w/vq/log.csv
]=])

# pipelines/quality_report.sh on two prompts (one walk, one jog) with the shipped model: the tables
# of docs/default-model.md "Motion quality after decoding", one row per family and the total
# (bone lengths, foot skating, root rise).
bipo_app_test(pipelines/quality_report_two_clips COMMAND ${CASE} ok [=[
  need motion-synth motion-generate motion-fix-feet motion-joints motion-info
  test -f $BIPO_SOURCE_DIR/models/bipo.safetensors || exit 77
  bin=$(dirname "$(command -v motion-generate)")
  BIPO_BUILD=$(dirname "$bin") FAMILIES="walk jog" PER_FAMILY=1 $BIPO_SOURCE_DIR/pipelines/quality_report.sh $TMP/q >$TMP/q.md
  cat $TMP/q.md
  grep -F "(2 motions)" $TMP/q.md
  grep -E "^[|] projected [(].--bone-lengths clip.[)] [|] 0[.]0000 [|]" $TMP/q.md
  grep -E "^[|] jog [|] 1 [|]" $TMP/q.md
  grep -E "^[|] [*][*]all[*][*] [|] 2 [|]" $TMP/q.md
  grep -F "| highest rise (m), mean |" $TMP/q.md
  test "$(grep -cE '^[|] [*][*]all[*][*] [|] 2 [|] [0-9.]+ [|] [0-9.]+ [|] [0-2] of 2 [|]' $TMP/q.md)" -eq 1
]=])
