# Smoke test of pipelines/prepare_dataset.sh on two clips (skipped without motion-render).
set(CASE sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/app_case.sh)
bipo_app_test(pipelines/prepare_dataset_help COMMAND ${PROJECT_SOURCE_DIR}/pipelines/prepare_dataset.sh --help
  PASS_REGEX "prepare_dataset.sh \\[-n N\\]")
bipo_app_test(pipelines/prepare_dataset_bad_args COMMAND ${CASE} fail
  "prepare_dataset.sh: error: expected DATASET and OUT, got 1 argument(s)"
  [=[$BIPO_SOURCE_DIR/pipelines/prepare_dataset.sh only_one]=])
bipo_app_test(pipelines/prepare_dataset_two_clips COMMAND ${CASE} ok [=[
  if ! command -v motion-render >/dev/null
  then
    echo "SKIPPED: motion-render is not built"
    exit 77
  fi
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
