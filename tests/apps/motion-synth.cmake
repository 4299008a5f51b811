# CTest cases of motion-synth.
set(SYNTH_TMP ${PROJECT_BINARY_DIR}/tmp/app_synth)
file(MAKE_DIRECTORY ${SYNTH_TMP})
bipo_app_test(synth/help COMMAND motion-synth --help PASS_REGEX "--family")
bipo_app_test(synth/list_families COMMAND motion-synth --list-families
  PASS_REGEX "walk\njog\n.*wave_left\nwave_right\n.*combo")
bipo_app_test(synth/unknown_family COMMAND sh -c
  "motion-synth --family moonwalk -o ${SYNTH_TMP}/x.npy || echo failed-ok"
  PASS_REGEX "motion-synth: error: unknown family 'moonwalk' \\(expected one of: walk, jog, .*\\)\nfailed-ok")
bipo_app_test(synth/bad_seconds COMMAND sh -c
  "motion-synth --family walk --seconds abc -o ${SYNTH_TMP}/x.npy || echo failed-ok"
  PASS_REGEX "--seconds.*failed-ok")
bipo_app_test(synth/dataset_needs_folder COMMAND sh -c "motion-synth --small || echo failed-ok"
  PASS_REGEX "motion-synth: error: a dataset needs an output folder: -o DIR\nfailed-ok")
# One clip: joints (T, 22, 3) in a .npy, or a record stream on stdout; same seed, same bytes.
bipo_app_test(synth/clip_deterministic COMMAND sh -c
  "motion-synth --family walk --seconds 4 --seed 1 -o ${SYNTH_TMP}/walk.npy --text ${SYNTH_TMP}/walk.txt && motion-synth --family walk --seconds 4 --seed 1 -o - > ${SYNTH_TMP}/walk.bipo && motion-synth --family walk --seconds 4 --seed 1 -o - | cmp - ${SYNTH_TMP}/walk.bipo && head -c 128 ${SYNTH_TMP}/walk.npy | tr -d '\\000' && wc -l < ${SYNTH_TMP}/walk.txt"
  PASS_REGEX "'shape': \\(81, 22, 3\\).*\n3\n?$")
# The README's first pipe: synthetic joints into the feature extractor.
bipo_app_test(synth/pipe_to_features COMMAND sh -c
  "motion-synth --family walk --seconds 4 --seed 1 | motion-features -o ${SYNTH_TMP}/walk_feats.npy && head -c 128 ${SYNTH_TMP}/walk_feats.npy | tr -d '\\000'"
  PASS_REGEX "'shape': \\(80, 263\\)")
bipo_app_test(synth/small_dataset COMMAND sh -c
  "rm -rf ${SYNTH_TMP}/ds && motion-synth --small --clips 6 --mirror -q -o ${SYNTH_TMP}/ds && ls ${SYNTH_TMP}/ds && ls ${SYNTH_TMP}/ds/new_joint_vecs | wc -l"
  PASS_REGEX "Mean.npy\nStd.npy\nall.txt\nnew_joint_vecs\nnew_joints\nsynthetic.h5\nsynthetic.json\ntest.txt\ntexts\ntrain.txt\ntrain_val.txt\nval.txt\n12\n?$")
# The pipeline builds a dataset from nothing (smoke test on two clips).
bipo_app_test(synth/pipeline_build_synthetic COMMAND sh -c
  "BIPO_BUILD=${PROJECT_BINARY_DIR} sh ${PROJECT_SOURCE_DIR}/pipelines/build_synthetic.sh ${SYNTH_TMP}/pipe --clips 2 -q && ls ${SYNTH_TMP}/pipe/new_joint_vecs"
  PASS_REGEX "build_synthetic.sh: 2 clips in .*/pipe\n.*000000.npy\n000001.npy")
