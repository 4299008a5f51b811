# CTest cases of motion-humanml3d (the whole recipe runs in tests/motion/data/humanml3d_build_test.cpp).
set(H3D_TMP ${PROJECT_BINARY_DIR}/tmp/app_humanml3d)
file(MAKE_DIRECTORY ${H3D_TMP})
bipo_app_test(humanml3d/help COMMAND motion-humanml3d --help PASS_REGEX "--amass.*--smplh.*--index")
bipo_app_test(humanml3d/missing_flag COMMAND sh -c "motion-humanml3d --amass a --index i -o o || echo failed-ok"
  PASS_REGEX "--smplh is required.*failed-ok")
bipo_app_test(humanml3d/missing_body_model COMMAND sh -c
  "motion-humanml3d --amass ${H3D_TMP} --smplh ${H3D_TMP}/nope --index ${H3D_TMP}/index.csv -o ${H3D_TMP}/out || echo failed-ok"
  PASS_REGEX "motion-humanml3d: error: body model '${H3D_TMP}/nope/male/model.npz': .*failed-ok")
