# install/downstream: install this build into a temporary prefix and use it from outside
# (install_test.sh). Needs the whole build (cmake --install copies every tool), so it runs in
# `ctest` after `cmake --build`; label "install" (ctest -L install).
find_program(BIPO_PKG_CONFIG pkg-config)
if(BIPO_BUILD_APPS AND BIPO_PKG_CONFIG)
  add_test(NAME install/downstream
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
            ${CMAKE_COMMAND} ${CMAKE_GENERATOR} ${CMAKE_CXX_COMPILER} ${CMAKE_INSTALL_LIBDIR}
            ${CMAKE_INSTALL_BINDIR} ${BIPO_INSTALL_MODELSDIR} "${Torch_DIR}")
  set(_pass "install: ok\n.*bipo_motion ${PROJECT_VERSION} from .*motion: [0-9]+ frames, 263 features, recovered 22 joints, SMPL-H poses \\([0-9]+, 156\\)\n")
  if(BIPO_WITH_TORCH)
    string(APPEND _pass "bipo: default models found .*bipo: installed models ok\n")
  endif()
  string(APPEND _pass "pkg-config libmotion: features \\([0-9]+, 263\\) round-trip ok\n")
  if(BIPO_WITH_TORCH)
    string(APPEND _pass ".*features +float32 .*no default [a-z]+ '<tmp>/moved/${BIPO_INSTALL_MODELSDIR}/.*")
  endif()
  string(APPEND _pass "install_test: ok")
  set_tests_properties(install/downstream PROPERTIES LABELS install TIMEOUT 600
    PASS_REGULAR_EXPRESSION "${_pass}")
endif()
