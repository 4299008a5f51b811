# Faults that a batch job meets (docs/apps.md "Faults"): a closed pipe downstream, a stream cut
# mid-record, a full disk or a file size limit, and kill -9 of a writer. Each case is bounded by
# `timeout` and leaves nothing behind in $TMP. (No semicolons in the scripts: CMake would split
# the COMMAND argument there.)
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)

# A closed pipe: every tool that streams records ends quietly (status 141 or 0, nothing on
# stderr), also when the parent shell ignores SIGPIPE.
bipo_app_test(faults/broken_pipe COMMAND ${CASE} ok [=[
  need motion-synth motion-features motion-joints motion-mirror motion-norm motion-parts motion-info
  motion-synth --small -q --no-pack -o $TMP/d
  motion-mirror $TMP/d -o $TMP/f.bipo          # 48 feature records, about 5 MB
  motion-joints $TMP/f.bipo -o $TMP/j.bipo
  check() {  # check NAME COMMAND...: run it into `head -c 100`
    name=$1
    shift
    {
      rc=0
      "$@" 2>$TMP/err || rc=$?
      echo $rc >$TMP/rc
    } | head -c 100 >/dev/null
    rc=$(cat $TMP/rc)
    if [ "$rc" != 141 ] && [ "$rc" != 0 ]
    then
      echo "FAIL: $name exited $rc"
      cat $TMP/err
      exit 1
    fi
    if [ -s $TMP/err ]
    then
      echo "FAIL: $name wrote to stderr:"
      cat $TMP/err
      exit 1
    fi
    echo "$name: quiet exit $rc"
  }
  for ignore in no yes
  do
    if [ $ignore = yes ]
    then
      trap '' PIPE   # the tools restore the default themselves
    fi
    check motion-mirror motion-mirror $TMP/d
    check motion-features motion-features $TMP/j.bipo
    check motion-joints motion-joints $TMP/f.bipo
    check motion-norm motion-norm $TMP/f.bipo --mean $TMP/d/Mean.npy --std $TMP/d/Std.npy
    check motion-parts motion-parts split $TMP/f.bipo
    check motion-info motion-info --json $TMP/f.bipo
    if command -v motion-tokenize >/dev/null && command -v motion-detokenize >/dev/null
    then
      check motion-tokenize motion-tokenize $TMP/f.bipo --threads 1
      motion-tokenize $TMP/f.bipo --threads 1 -o $TMP/t.bipo
      check motion-detokenize motion-detokenize $TMP/t.bipo --threads 1
    fi
  done
]=])

# A stream cut mid-record on stdin: one line naming the record and the byte where it starts.
# With -o FILE the whole run is refused (no file); on stdout the records before the cut are
# already out, and the tool stops at the cut.
bipo_app_test(faults/cut_stream_refused COMMAND ${CASE} fail
  "truncated payload: expected"
  [=[motion-synth --small -q --no-pack -o $TMP/d
     motion-mirror $TMP/d | head -c 150000 > $TMP/cut.bipo
     motion-mirror - -o $TMP/out.bipo < $TMP/cut.bipo]=])
bipo_app_test(faults/cut_stream_offset COMMAND ${CASE} ok [=[
  motion-synth --small -q --no-pack -o $TMP/d
  motion-mirror $TMP/d | head -c 150000 > $TMP/cut.bipo
  rc=0
  motion-mirror - < $TMP/cut.bipo > $TMP/part.bipo 2>$TMP/err || rc=$?
  cat $TMP/err
  test $rc = 1
  test $(wc -l < $TMP/err) = 1
  # The cut record is named with the byte where it starts: the input up to that byte holds
  # exactly the n records before it, whole.
  at=$(sed -n 's/.*the record starts at byte \([0-9]*\) of the input.*/\1/p' $TMP/err)
  n=$(sed -n "s/.*record \([0-9]*\) ('.*/\1/p" $TMP/err)
  test "$at" -gt 16
  test "$at" -lt 150000
  head -c $at $TMP/cut.bipo > $TMP/prefix.bipo
  motion-info - < $TMP/prefix.bipo 2>$TMP/err2 | wc -l | grep -qx "$n"
  grep -F "stream ends after $n records without its end marker" $TMP/err2
  # The records before the cut went out whole on stdout: they read back (mirrored twice).
  motion-info - < $TMP/part.bipo 2>&1 | grep -F " 000001 "
]=])

# A file size limit (ulimit -f; a full disk fails the same write): one line naming the output
# file, a non-zero exit, and no partial file.
bipo_app_test(faults/file_size_limit COMMAND ${CASE} fail
  "writing record 0 ('M000000') failed (disk full or over the file size limit?)"
  [=[motion-synth --small -q --no-pack -o $TMP/d
     ulimit -f 64
     motion-mirror $TMP/d -o $TMP/out.bipo]=])
bipo_app_test(faults/file_size_limit_npy COMMAND ${CASE} fail "write failed (disk full?)"
  [=[motion-synth --family walk --seconds 10 -o $TMP/w.npy
     ulimit -f 16
     motion-features $TMP/w.npy -o $TMP/out.npy]=])

# kill -9 of a writer mid-run: the destination is the old file, untouched; a later run succeeds.
bipo_app_test(faults/kill_render COMMAND ${CASE} ok [=[
  need motion-synth motion-render
  motion-synth --small -q --no-pack -o $TMP/d
  motion-render $TMP/d --limit 1 --size 96x96 -o $TMP/v.mp4
  cp $TMP/v.mp4 $TMP/old.mp4
  motion-render $TMP/d --size 480x480 -o $TMP/v.mp4 2>/dev/null & pid=$!
  sleep 1.5
  kill -9 $pid 2>/dev/null || true
  wait $pid || true
  cmp $TMP/v.mp4 $TMP/old.mp4
  timeout 120 motion-render $TMP/d --limit 2 --size 96x96 -o $TMP/v.mp4
  cmp -s $TMP/v.mp4 $TMP/old.mp4 && exit 1 || true
]=])
bipo_app_test(faults/kill_pack COMMAND ${CASE} ok [=[
  need motion-synth motion-pack motion-info
  motion-synth --clips 1200 -q --no-pack -o $TMP/d
  motion-pack $TMP/d --split test -o $TMP/p.h5
  cp $TMP/p.h5 $TMP/old.h5
  motion-pack $TMP/d -o $TMP/p.h5 2>/dev/null & pid=$!
  sleep 0.5
  kill -9 $pid 2>/dev/null || true
  wait $pid || true
  cp $TMP/p.h5 $TMP/killed.h5
  timeout 120 motion-pack $TMP/d -o $TMP/p.h5
  full=$(stat -c %s $TMP/p.h5)
  echo "complete pack: $full bytes"
  # The destination after the kill is the old pack, or (on a machine fast enough to finish in
  # 0.5 s) the complete new one, never a partial file. A pack's bytes carry HDF5 timestamps,
  # so the complete one is recognised by its size.
  if cmp -s $TMP/killed.h5 $TMP/old.h5
  then
    echo "after the kill: the old pack"
  else
    test "$(stat -c %s $TMP/killed.h5)" = "$full"
    echo "after the kill: the complete new pack"
  fi
]=])
bipo_app_test(faults/kill_generate COMMAND ${CASE} ok [=[
  need motion-generate
  timeout 120 motion-generate --text "a person walks" --seed 1 -o $TMP/g.bipo
  cp $TMP/g.bipo $TMP/old.bipo
  yes "a person jumps" | head -n 400 > $TMP/prompts.txt
  motion-generate --text-file $TMP/prompts.txt --seed 2 --threads 1 -o $TMP/g.bipo 2>/dev/null & pid=$!
  sleep 2
  kill -9 $pid 2>/dev/null || true
  wait $pid || true
  cmp $TMP/g.bipo $TMP/old.bipo
  timeout 120 motion-generate --text "a person jumps" --seed 3 -o $TMP/g.bipo
  cmp -s $TMP/g.bipo $TMP/old.bipo && exit 1 || true
]=])

# A full disk: a 64 KiB tmpfs, mounted in a mount namespace of the test's own
# (tests/apps/full_disk.sh; skipped where none can be mounted). Each writer gives one line naming
# the file, a non-zero exit, and leaves nothing on the full disk (no partial or temporary file).
bipo_app_test(faults/full_disk COMMAND ${CASE} ok [=[
  need motion-synth motion-features motion-mirror motion-export motion-render
  full() {
    sh $BIPO_SOURCE_DIR/tests/apps/full_disk.sh 64k $TMP/full "$@"
  }
  motion-synth --small -q --no-pack -o $TMP/d
  motion-synth --family walk --seconds 10 --seed 1 -o $TMP/w.npy
  full "'$TMP/full/out.bipo': writing record" motion-mirror $TMP/d -o $TMP/full/out.bipo
  full "'$TMP/full/out.npy': write failed (disk full?)" motion-features $TMP/w.npy -o $TMP/full/out.npy
  full "'$TMP/full/out.bvh': write failed (disk full?)" motion-export $TMP/w.npy -o $TMP/full/out.bvh
  full "'$TMP/full/out.glb': write failed (disk full?)" motion-export $TMP/w.npy -o $TMP/full/out.glb
  full "'$TMP/full/out.npz': write failed (disk full?)" motion-export $TMP/w.npy -o $TMP/full/out.npz
  full "'$TMP/full/out.mp4': the encoder wrote no readable video (disk full?)" motion-render $TMP/w.npy --size 96x96 -o $TMP/full/out.mp4
  full "'$TMP/full/out.png': write failed (disk full?)" motion-render $TMP/w.npy --size 480x480 -o $TMP/full/out.png
]=])
bipo_app_test(faults/full_disk_models COMMAND ${CASE} ok [=[
  need motion-synth motion-features motion-generate motion-edit
  full() {
    sh $BIPO_SOURCE_DIR/tests/apps/full_disk.sh 64k $TMP/full "$@"
  }
  export OPENBLAS_NUM_THREADS=1
  motion-synth --family walk --seconds 10 --seed 1 | motion-features -o $TMP/f.npy
  full "'$TMP/full/out.bipo': writing record 0 ('gen0000') failed" motion-generate --text 'a person walks' --seed 1 --threads 1 -o $TMP/full/out.bipo
  full "'$TMP/full/out.npy': write failed (disk full?)" motion-generate --text 'a person walks' --seed 1 --threads 1 -o $TMP/full/out.npy
  full "'$TMP/full/out.npy': write failed (disk full?)" motion-edit $TMP/f.npy --inpaint --text 'a person jumps' --seed 1 --threads 1 -o $TMP/full/out.npy
  full "'$TMP/full/out.bipo': writing record 0" motion-edit $TMP/f.npy --inpaint --text 'a person jumps' --seed 1 --threads 1 -o $TMP/full/out.bipo
]=])

# motion-edit --batch 32 over a dataset folder, killed and run again (docs/apps.md "Faults"):
# with -o the output is all or nothing (absent, or the old file, after a kill), and the run
# again gives every record once, in the input's order, the same bytes as before. On
# stdout, what went out before the kill is a byte prefix of the whole output: whole records.
bipo_app_test(faults/kill_edit_batch COMMAND ${CASE} ok [=[
  need motion-synth motion-edit motion-info
  export OPENBLAS_NUM_THREADS=1
  motion-synth --clips 96 -q --no-pack -o $TMP/d
  set -- motion-edit $TMP/d --inpaint --seed 1 --threads 1
  t0=$(date +%s%N)
  timeout 300 "$@" --batch 32 -o $TMP/ref.bipo
  span=$((($(date +%s%N) - t0) / 1000000))
  # every record once, in the input's order
  motion-info $TMP/d | grep ' features ' | awk '{print $2}' >$TMP/names.in
  motion-info $TMP/ref.bipo | grep ' features ' | awk '{print $2}' >$TMP/names.out
  test "$(wc -l <$TMP/names.in)" = 96
  cmp $TMP/names.in $TMP/names.out
  echo "96 records in $span ms"
  # killed at three points: nothing at the destination, then the old file kept
  # (a run that ends before its kill, the machine being faster than for the reference, must
  # have written the whole output)
  for frac in 1 2 3
  do
    "$@" --batch 32 -o $TMP/out.bipo 2>/dev/null & pid=$!
    sleep $((span * frac / 8 / 1000)).$(printf %03d $((span * frac / 8 % 1000)))
    kill -9 $pid 2>/dev/null || true
    rc=0
    wait $pid || rc=$?
    if [ $rc = 0 ]
    then
      cmp $TMP/ref.bipo $TMP/out.bipo
      rm $TMP/out.bipo
    else
      test ! -e $TMP/out.bipo
    fi
  done
  cp $TMP/ref.bipo $TMP/old.bipo
  printf 'not a stream' >$TMP/out.bipo
  "$@" --batch 32 -o $TMP/out.bipo 2>/dev/null & pid=$!
  sleep $((span / 4 / 1000)).$(printf %03d $((span / 4 % 1000)))
  kill -9 $pid 2>/dev/null || true
  rc=0
  wait $pid || rc=$?
  if [ $rc != 0 ]
  then
    test "$(cat $TMP/out.bipo)" = "not a stream"
  fi
  # run again: the same bytes as the uninterrupted run (with another --batch too:
  # determinism/batch)
  timeout 300 "$@" --batch 32 -o $TMP/out.bipo
  cmp $TMP/ref.bipo $TMP/out.bipo
  # on stdout, the records before the kill are out whole: a byte prefix of the whole output
  "$@" --batch 32 >$TMP/part.bipo 2>/dev/null & pid=$!
  sleep $((span / 2 / 1000)).$(printf %03d $((span / 2 % 1000)))
  kill -9 $pid 2>/dev/null || true
  wait $pid || true
  size=$(stat -c %s $TMP/part.bipo)
  echo "stdout at the kill: $size of $(stat -c %s $TMP/ref.bipo) bytes"
  cmp -n $size $TMP/part.bipo $TMP/ref.bipo
  rm $TMP/out.bipo $TMP/part.bipo
]=])
