# kill -9 of a trainer while it writes its checkpoints (docs/apps.md "Faults"): at random points,
# again and again, each time resumed (or started again where no checkpoint pair exists yet).
# After every kill the checkpoint loads; in the end the run equals an uninterrupted one, byte for
# byte, log.csv included (no row lost or doubled). (No semicolons in the scripts.)
include(${CMAKE_CURRENT_LIST_DIR}/tiny_bipo.cmake)
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)

# killed_runs COMMAND...: runs COMMAND (a trainer writing to $RUN) up to $KILLS times, each killed
# with -9 after a random delay of 0.3 s to 0.3 s + $SPAN/3 ms, then once more to the end. Before each start, it
# adds --resume where $RUN/last.state exists. After each kill, `after_kill` runs (the checks).
set(KILLED_RUNS [=[
  export OPENBLAS_NUM_THREADS=1
  killed_runs() {
    k=0
    while :
    do
      resume=
      if [ -f $RUN/last.state ]
      then
        resume=--resume
      fi
      rc=0
      if [ $k -lt $KILLS ]
      then
        "$@" $resume 2>>$TMP/train.err & pid=$!
        ms=$((300 + $(od -An -N2 -tu2 /dev/urandom) % (SPAN / 3)))
        sleep $((ms / 1000)).$(printf %03d $((ms % 1000)))
        kill -9 $pid 2>/dev/null || true
        wait $pid || rc=$?
      else
        timeout 300 "$@" $resume 2>>$TMP/train.err || rc=$?
      fi
      if [ $rc = 0 ]
      then
        echo "run $k: finished"
        break
      fi
      if [ $rc != 137 ]
      then
        echo "FAIL: run $k exited $rc"
        cat $TMP/train.err
        exit 1
      fi
      echo "run $k: killed after $ms ms: $(ls $RUN 2>/dev/null | tr '\n' ' ')"
      after_kill
      k=$((k + 1))
    done
  }
]=])

if(TARGET motion-train-vq AND TARGET motion-tokenize AND TARGET motion-synth)
  set(_script [=[
  motion-synth --small -q --no-pack -o $TMP/d
  motion-synth --family walk --seconds 2 --seed 1 | motion-features -o $TMP/clip.npy
  set -- motion-train-vq $TMP/d --root-width 8 --width 8 --codes 16 --depth 1 --batch 2 --window 32 --warmup 2 --iters 58 --eval-every 1 --val-clips 1 --val-split test --seed 1 --threads 1
  t0=$(date +%s%N)
  timeout 300 "$@" -o $TMP/ref 2>/dev/null
  SPAN=$((($(date +%s%N) - t0) / 1000000))
  echo "uninterrupted: $SPAN ms"
  RUN=$TMP/run KILLS=8
  after_kill() {
    # Whatever the kill left is whole: the checkpoints load.
    for f in last.tok best.tok last.prev.tok
    do
      if [ -f $RUN/$f ]
      then
        motion-tokenize $TMP/clip.npy -m $RUN/$f --threads 1 -o $TMP/t.bipo
      fi
    done
  }
  killed_runs "$@" -o $RUN
  cmp $TMP/ref/last.tok $RUN/last.tok
  cmp $TMP/ref/best.tok $RUN/best.tok
  cmp $TMP/ref/log.csv $RUN/log.csv
  echo "killed and resumed: the same bytes as the uninterrupted run"
]=])
  bipo_app_test(faults/kill_train_vq COMMAND ${CASE} ok "${KILLED_RUNS}${_script}")
  set_tests_properties(app/faults/kill_train_vq PROPERTIES TIMEOUT 600)
endif()

if(TARGET motion-train-bipo AND TARGET motion-train-vq AND TARGET motion-generate)
  bipo_tiny_test(faults/kill_train_bipo ok "${KILLED_RUNS}" [=[
  set -- motion-train-bipo $TINY/train.bipo --val $TINY/train.bipo --val-items 4 --batch 4 --embed-dim 16 --layers 1 --heads 2 --iters 40 --save-every 1 --threads 1 --seed 3 --cache-dir $TMP/cache
  t0=$(date +%s%N)
  timeout 300 "$@" -o $TMP/ref.safetensors --run $TMP/ref 2>/dev/null
  SPAN=$((($(date +%s%N) - t0) / 1000000))
  echo "uninterrupted: $SPAN ms"
  RUN=$TMP/run KILLS=8
  after_kill() {
    for f in last.safetensors best.safetensors last.prev.safetensors out.safetensors
    do
      if [ -f $RUN/$f ]
      then
        motion-generate --model $RUN/$f --tokenizer $TINY/tiny.tok --text 'a person walks' --length 8 --seed 1 -o $TMP/g.bipo
      fi
    done
  }
  killed_runs "$@" -o $RUN/out.safetensors --run $RUN
  cmp $TMP/ref/last.safetensors $RUN/last.safetensors
  cmp $TMP/ref/best.safetensors $RUN/best.safetensors
  cmp $TMP/ref/log.csv $RUN/log.csv
  cmp $TMP/ref.safetensors $RUN/out.safetensors
  echo "killed and resumed: the same bytes as the uninterrupted run"
]=])
  set_tests_properties(app/faults/kill_train_bipo PROPERTIES TIMEOUT 600)

  # What a kill between the two checkpoint writes leaves, made by hand: the weights of iteration
  # 3, the state of iteration 2, and the weights of 2 kept as last.prev.safetensors. The resume
  # starts from the matching pair and ends as the uninterrupted run. Without last.prev, the
  # mismatch is refused (before the fix it trained on: weights of 3 with the state of 2).
  bipo_tiny_test(faults/train_bipo_resume_between_writes ok [=[
  export OPENBLAS_NUM_THREADS=1
  set -- $TINY/train.bipo --batch 4 --embed-dim 16 --layers 1 --heads 2 --save-every 1 --threads 1 --seed 3 --cache-dir $TMP/cache
  motion-train-bipo "$@" --iters 4 -o $TMP/ref.safetensors --run $TMP/ref 2>/dev/null
  motion-train-bipo "$@" --iters 2 -o $TMP/a.safetensors --run $TMP/a 2>/dev/null
  cp -r $TMP/a $TMP/b
  motion-train-bipo "$@" --iters 3 -o $TMP/b.safetensors --run $TMP/b --resume 2>/dev/null
  mkdir $TMP/c
  cp $TMP/b/last.safetensors $TMP/b/log.csv $TMP/a/last.state $TMP/c/
  cp $TMP/a/last.safetensors $TMP/c/last.prev.safetensors
  cp -r $TMP/c $TMP/e
  rm $TMP/e/last.prev.safetensors
  motion-train-bipo "$@" --iters 4 -o $TMP/c.safetensors --run $TMP/c --resume 2>$TMP/err
  grep -F "the run stopped between its two checkpoint files: resuming from '$TMP/c/last.prev.safetensors'" $TMP/err
  cmp $TMP/ref/last.safetensors $TMP/c/last.safetensors
  cmp $TMP/ref/log.csv $TMP/c/log.csv
  if motion-train-bipo "$@" --iters 4 -o $TMP/e.safetensors --run $TMP/e --resume 2>$TMP/err
  then
    echo "FAIL: resumed on a mismatched pair"
    exit 1
  fi
  cat $TMP/err
  grep -F -e "--resume: '$TMP/e/last.safetensors' is at iteration 3 but '$TMP/e/last.state' at iteration 2" $TMP/err
]=])
endif()

# A full disk under a trainer's run folder (docs/apps.md "Faults"): tmpfs of 1/8 .. 7/8 of what
# the uninterrupted run leaves (tests/apps/full_disk.sh). Each time the trainer stops with one
# line that names a file of the run and says "disk full?", a non-zero exit and no temporary file
# (only the run's own files stay, whole), and what it left resumes on a real disk (--resume, or a
# start again where no state was written) to the uninterrupted run's bytes. $TMP/train.sh RUN
# [ARGS] trains into RUN. (Before the fix, torch's archive writer aborted the process on a full
# disk, leaving last.state.tmp.)
set(FULL_RUNS [=[
  export OPENBLAS_NUM_THREADS=1
  full_runs() {
    sh $TMP/train.sh $TMP/ref
    total=$(du -sk $TMP/ref | cut -f1)
    for k in 1 2 3 4 5 6 7
    do
      size=$((total * k / 8 + 8))k
      rm -rf $TMP/saved
      out=$(FULL_ALLOW="$KEEP" sh $BIPO_SOURCE_DIR/tests/apps/full_disk.sh $size $TMP/full "disk full?" sh -c "sh $TMP/train.sh $TMP/full/run
        rc=\$?
        cp -r $TMP/full/run $TMP/saved 2>/dev/null
        exit \$rc") || { echo "$out"
        exit 1
      }
      echo "$out" | grep -qF "'$TMP/full/run/" || { echo "FAIL: the message names no file of the run: $out"
        exit 1
      }
      echo "tmpfs $size of ${total}k: $(echo "$out" | head -1) (left: $(ls $TMP/saved 2>/dev/null | tr '\n' ' '))"
      mkdir -p $TMP/saved
      if [ -f $TMP/saved/last.state ]
      then
        timeout 300 sh $TMP/train.sh $TMP/saved --resume
      else
        timeout 300 sh $TMP/train.sh $TMP/saved
      fi
      for f in $COMPARE
      do
        cmp $TMP/ref/$f $TMP/saved/$f
      done
    done
    echo "every full disk: one line, no temporary file, and the resumed run equals the uninterrupted one"
  }
]=])

if(TARGET motion-train-vq AND TARGET motion-synth)
  set(_script [=[
  need motion-synth motion-train-vq
  motion-synth --small -q --no-pack -o $TMP/d
  cat >$TMP/train.sh <<EOF
run=\$1
shift
exec motion-train-vq $TMP/d --root-width 8 --width 8 --codes 16 --depth 1 --batch 2 --window 32 --warmup 2 --iters 10 --eval-every 1 --val-clips 1 --val-split test --seed 1 --threads 1 --log-level error -o \$run "\$@"
EOF
  KEEP='run|run/(log\.csv|loss\.png|last\.tok|last\.prev\.tok|best\.tok|last\.state)'
  COMPARE='last.tok best.tok log.csv'
  full_runs
]=])
  bipo_app_test(faults/full_disk_train_vq COMMAND ${CASE} ok "${FULL_RUNS}${_script}")
  set_tests_properties(app/faults/full_disk_train_vq PROPERTIES TIMEOUT 300)
endif()

if(TARGET motion-train-bipo AND TARGET motion-train-vq)
  bipo_tiny_test(faults/full_disk_train_bipo ok "${FULL_RUNS}" [=[
  cat >$TMP/train.sh <<EOF
run=\$1
shift
exec motion-train-bipo $TINY/train.bipo --val $TINY/train.bipo --val-items 4 --batch 4 --embed-dim 16 --layers 1 --heads 2 --iters 8 --save-every 1 --threads 1 --seed 3 --cache-dir $TMP/cache --log-level error -o \$run/out.safetensors --run \$run "\$@"
EOF
  KEEP='run|run/(log\.csv|loss\.png|last\.safetensors|last\.prev\.safetensors|best\.safetensors|last\.state|out\.safetensors)'
  COMPARE='last.safetensors best.safetensors log.csv out.safetensors'
  full_runs
]=])
  set_tests_properties(app/faults/full_disk_train_bipo PROPERTIES TIMEOUT 300)
endif()
