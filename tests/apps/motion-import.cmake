# CTest cases of motion-import on real captured BVH files (shared data, bvh/) and on fixtures.
# The real files are read from $BIPO_TEST_DATA (or the configured default) at run time; the
# cases are skipped when they are absent.
set(IM_TMP ${PROJECT_BINARY_DIR}/tmp/app_import)
file(MAKE_DIRECTORY ${IM_TMP})
set(IM_DATA "D=\${BIPO_TEST_DATA:-\$BIPO_TEST_DATA_DEFAULT}/bvh\nif ! test -d \$D\nthen echo SKIPPED: no \$D\nexit 77\nfi")
bipo_app_test(import/missing_input COMMAND sh -c "motion-import ${IM_TMP}/nope.bvh -o ${IM_TMP}/x.npy || echo failed-ok"
  PASS_REGEX "motion-import: error: '.*nope.bvh': no such file\nfailed-ok")
bipo_app_test(import/bad_units COMMAND sh -c "motion-import x.bvh --units km || echo failed-ok"
  PASS_REGEX "motion-import: error: --units: km not in \\{auto,m,cm,mm,in,cmu\\} \\(see --help\\)\nfailed-ok")
bipo_app_test(import/missing_chain COMMAND sh -c
  "(motion-import ${PROJECT_SOURCE_DIR}/tests/data/apps/no_arms.bvh -o ${IM_TMP}/no_arms.npy 2>&1 || echo failed-ok) && (test -e ${IM_TMP}/no_arms.npy || echo no-output)"
  PASS_REGEX "^motion-import: error: '.*no_arms.bvh': cannot find the body: no left arm: no chain leaves the spine \\(Hips > Spine > Chest > Head\\) to the left\nfailed-ok\nno-output\n$")
# Every real file imports with no flags; frames = duration x 20 fps.
bipo_app_test(import/real_cmu_cgspeed COMMAND sh -c
  "${IM_DATA}\nmotion-import $D/cmu_01_01_cgspeed.bvh --show-map -o ${IM_TMP}/cmu.npy && motion-info ${IM_TMP}/cmu.npy"
  PASS_REGEX "preset hierarchy, cmu units.*left_collar <- synthesized: halfway Spine1 > LeftArm.*left_shoulder <- LeftArm.*units cmu.*joints +float32 \\(459, 22, 3\\)")
bipo_app_test(import/real_daz COMMAND sh -c
  "${IM_DATA}\nmotion-import $D/cmu_03_03_daz_poser_rig.bvh --show-map --features -o ${IM_TMP}/daz.npy && motion-info ${IM_TMP}/daz.npy"
  PASS_REGEX "left_hip <- lThigh.*left_foot <- End Site of lFoot.*left_shoulder <- lShldr.*units cm .*features +float32 \\(49, 263\\)")
bipo_app_test(import/real_3dsmax_crlf COMMAND sh -c
  "${IM_DATA}\nmotion-import $D/cmu_10_01_3dsmax_rig_crlf.bvh --show-map -o ${IM_TMP}/max.npy && motion-info ${IM_TMP}/max.npy"
  PASS_REGEX "left_foot <- synthesized: toe.*left_shoulder <- LeftShoulder.*knees bend forward.*units in .*joints +float32 \\(134, 22, 3\\)")
bipo_app_test(import/real_pybvh_zup COMMAND sh -c
  "${IM_DATA}\nmotion-import $D/pybvh_test3_zup_inches_fingers.bvh --show-map -o ${IM_TMP}/zup.npy && motion-info ${IM_TMP}/zup.npy"
  PASS_REGEX "in units -> m x0.0254, z-up.*up axis \\+Z from the pelvis -> head direction in the data \\(the rest pose is authored otherwise\\).*joints +float32 \\(17, 22, 3\\)")
# --units, --axis and --map still override the detection (a map may name only some joints).
bipo_app_test(import/override_map COMMAND sh -c
  "${IM_DATA}\nprintf 'spine2 = abdomen  # ours = theirs\\n' > ${IM_TMP}/daz_map.txt && motion-import $D/cmu_03_03_daz_poser_rig.bvh --map ${IM_TMP}/daz_map.txt --show-map -o ${IM_TMP}/daz_map.npy"
  PASS_REGEX "body found by hierarchy and map '.*daz_map.txt'.*spine1 <- synthesized.*spine2 <- abdomen \\(from the map\\)")
bipo_app_test(import/override_units COMMAND sh -c
  "${IM_DATA}\nmotion-import $D/cmu_03_03_daz_poser_rig.bvh --units in --axis y-up -o ${IM_TMP}/daz_in.npy"
  PASS_REGEX "preset hierarchy, in units -> m x0.0254, y-up")
# Our own exports: the hierarchy finder gives the same bytes as mapping by our names, for a few
# families with the T-pose and the first-frame rest pose.
bipo_app_test(import/hierarchy_equals_names COMMAND sh -c
  "for f in walk squat kick_left raise_both_arms\ndo for r in tpose first-frame\ndo motion-synth --family \$f --seconds 2 --seed 4 -o - | motion-features | motion-export --rest-pose \$r -o ${IM_TMP}/own.bvh --log-level quiet && motion-import ${IM_TMP}/own.bvh -o ${IM_TMP}/own_a.npy --log-level quiet && motion-import ${IM_TMP}/own.bvh --preset ours -o ${IM_TMP}/own_b.npy --log-level quiet && cmp ${IM_TMP}/own_a.npy ${IM_TMP}/own_b.npy && echo \"\$f \$r same\"\ndone\ndone"
  PASS_REGEX "walk tpose same\nwalk first-frame same\nsquat tpose same\nsquat first-frame same\nkick_left tpose same\nkick_left first-frame same\nraise_both_arms tpose same\nraise_both_arms first-frame same")
