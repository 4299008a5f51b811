# motion-train-vq (built only once motion::Loader exists).
if(TARGET motion-train-vq)
  set(TV_DATA "\${BIPO_TEST_DATA:-\$BIPO_TEST_DATA_DEFAULT}/humanml3d-samples")
  bipo_app_test(train_vq_help COMMAND motion-train-vq --help PASS_REGEX "Trains the part VQ-VAE")
  bipo_app_test(train_vq_bad_recon COMMAND motion-train-vq nowhere -o tv_bad --recon huber
    PASS_REGEX "recon = huber: must be l1_smooth, l1 or l2")
  bipo_app_test(train_vq_missing_data COMMAND motion-train-vq nonexistent_dataset -o tv_missing
    PASS_REGEX "motion-train-vq: error: .*nonexistent_dataset")
  bipo_app_test(train_vq_tiny_run COMMAND sh -c
    "test -d ${TV_DATA} || exit 77 && rm -rf tv_run && motion-train-vq ${TV_DATA} -o tv_run --root-width 8 --width 8 --codes 16 --depth 1 --batch 2 --window 32 --warmup 2 --iters 4 --eval-every 2 --val-split test && motion-train-vq ${TV_DATA} -o tv_run --resume && test -f tv_run/loss.png && test -f tv_run/best.tok && cat tv_run/log.csv"
    PASS_REGEX "iteration,lr,loss.*val_mpjpe_aligned_mm\n1,.*\n5,")
  # Every row has the header's columns (the resumed rows included); --validate on the run's
  # tokenizer prints one JSON line.
  bipo_app_test(train_vq_validate COMMAND sh -c
    "test -d ${TV_DATA} || exit 77 && rm -rf tv_val && motion-train-vq ${TV_DATA} -o tv_val --root-width 8 --width 8 --codes 16 --depth 1 --batch 2 --window 32 --warmup 2 --iters 2 --eval-every 2 --val-split test && awk -F, 'NR == 1 { n = NF } NF != n { print \"row \" NR \" has \" NF \" columns\" } NF != n { bad = 1 } END { exit bad }' tv_val/log.csv && motion-train-vq ${TV_DATA} --validate tv_val/best.tok --val-split test --val-clips 2"
    PASS_REGEX "\\{\"clips\":[1-9][0-9]*,\"feature_l1\":[0-9.e-]+,\"mpjpe_aligned_mm\":[0-9.e-]+,\"mpjpe_mm\":[0-9.e-]+,\"poses\":[0-9]+,\"split\":\"test\",\"tokenizer\":\"tv_val/best.tok\"\\}")
  bipo_app_test(train_vq_validate_excludes_output COMMAND motion-train-vq nowhere --validate a.tok -o run
    PASS_REGEX "--output excludes --validate|--validate excludes --output")
  bipo_app_test(train_vq_needs_output COMMAND motion-train-vq nowhere
    PASS_REGEX "--output is required")
  # --parts retrains some parts of an --init tokenizer (tests/bipo/vq_trainer_test.cpp checks
  # the kept parts bit for bit); without the file the run stops naming the flag.
  bipo_app_test(train_vq_parts_needs_init COMMAND sh -c
    "test -d ${TV_DATA} || exit 77 && motion-train-vq ${TV_DATA} -o tv_parts --parts Root,L_Arm"
    PASS_REGEX "motion-train-vq: error: training only the parts Root, L_Arm needs the tokenizer that holds the others \\(--init\\)")
endif()
