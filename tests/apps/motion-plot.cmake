set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
# $FIX/train_log.csv: a training log with a loss every row and a validation value in some.
bipo_app_test(plot/help COMMAND motion-plot --help PASS_REGEX "Example:\n  motion-plot ")
bipo_app_test(plot/missing_file COMMAND ${CASE} fail
  "motion-plot: error: 'nope.csv': no such file" [=[motion-plot nope.csv -y loss -o $TMP/out.png]=])
bipo_app_test(plot/no_y COMMAND ${CASE} fail
  "motion-plot: error: --y is required (see --help)" [=[motion-plot $FIX/train_log.csv -o $TMP/out.png]=])
bipo_app_test(plot/unknown_column COMMAND ${CASE} fail
  "train_log.csv: no column 'val_ar' (it has: iteration, lr, loss, val_loss)"
  [=[motion-plot $FIX/train_log.csv -y val_ar -o $TMP/out.png]=])
bipo_app_test(plot/bad_row COMMAND ${CASE} fail
  "b.csv: line 3, column 'loss': expected a number, got '1.5.2'" [=[
  printf 'iteration,loss\n1,2.0\n2,1.5.2\n' >$TMP/b.csv
  motion-plot $TMP/b.csv -y loss -o $TMP/out.png]=])
bipo_app_test(plot/labels_count COMMAND ${CASE} fail
  "motion-plot: error: --label: 1 labels for 2 files (give one per file, or none)"
  [=[motion-plot $FIX/train_log.csv $FIX/train_log.csv -y loss --label one -o $TMP/out.png]=])
bipo_app_test(plot/log_of_negative COMMAND ${CASE} fail
  "motion-plot: error: plot: series 'loss' has y = -1 at x = 2, which a log axis cannot show (drop --log-y)" [=[
  printf 'iteration,loss\n1,2.0\n2,-1\n' >$TMP/b.csv
  motion-plot $TMP/b.csv -y loss --log-y -o $TMP/out.png]=])
# Two runs, two columns, smoothing; the PNG has the requested size (its IHDR), the same input gives
# the same bytes, stdout works as the output and stdin as an input.
bipo_app_test(plot/happy COMMAND ${CASE} ok [=[
  mkdir -p $TMP/run_a $TMP/run_b
  cp $FIX/train_log.csv $TMP/run_a/log.csv
  cp $FIX/train_log.csv $TMP/run_b/log.csv
  motion-plot $TMP/run_a/log.csv $TMP/run_b/log.csv -y loss,val_loss --smooth 2 --size 640x360 --title t -o $TMP/p.png
  test "$(od -An -tx1 -N8 $TMP/p.png | tr -d ' ')" = 89504e470d0a1a0a
  test "$(od -An -tu1 -j16 -N8 $TMP/p.png | tr -s ' ')" = ' 0 0 2 128 0 0 1 104'
  motion-plot $TMP/run_a/log.csv $TMP/run_b/log.csv -y loss,val_loss --smooth 2 --size 640x360 --title t -o - > $TMP/q.png
  cmp $TMP/p.png $TMP/q.png
  motion-plot - -y val_loss -x iteration --log-y -o $TMP/r.png < $TMP/run_a/log.csv 2>$TMP/err
  if ! grep -q '1 curve(s) from 1 file(s)' $TMP/err
  then cat $TMP/err
  exit 1
  fi
  test -s $TMP/r.png
]=])
