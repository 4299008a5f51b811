find_package(Catch2 REQUIRED)
include(Catch)

# Test data: tests call bipo_test::data_dir(), which reads $BIPO_TEST_DATA or this default.
add_library(test_common STATIC ${CMAKE_CURRENT_SOURCE_DIR}/common/test_main.cpp
                               ${CMAKE_CURRENT_SOURCE_DIR}/common/test_data.cpp)
target_include_directories(test_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(test_common PUBLIC Catch2::Catch2 motion)
target_compile_definitions(test_common PRIVATE
  BIPO_TEST_DATA_DEFAULT="${BIPO_TEST_DATA_DEFAULT}"
  BIPO_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BIPO_BINARY_DIR="${PROJECT_BINARY_DIR}")

# A test that needs data that is not there exits with 77, which CTest reports as skipped.
set(BIPO_SKIP_CODE 77)

# tests/motion/<concern>/<unit>_test.cpp tests motion/<concern>/<unit>.h; shared helpers sit in tests/motion/.
file(GLOB_RECURSE MOTION_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/motion/*_test.cpp)
add_executable(motion_tests ${MOTION_TEST_SOURCES})
target_link_libraries(motion_tests PRIVATE test_common motion ${HDF5_C_LIBRARIES})
# h5pack_test edits a pack's attributes with the HDF5 C API to test version rejection.
target_include_directories(motion_tests PRIVATE ${HDF5_C_INCLUDE_DIRS} ${CMAKE_CURRENT_SOURCE_DIR}/motion)
catch_discover_tests(motion_tests TEST_PREFIX "motion/" PROPERTIES SKIP_RETURN_CODE ${BIPO_SKIP_CODE})

if(BIPO_WITH_TORCH)
  file(GLOB BIPO_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bipo/*_test.cpp)
  if(BIPO_TEST_SOURCES)
    add_executable(bipo_tests ${BIPO_TEST_SOURCES})
    target_link_libraries(bipo_tests PRIVATE test_common bipo)
    if(TARGET bipo_train)
      target_link_libraries(bipo_tests PRIVATE bipo_train)
    endif()
    target_precompile_headers(bipo_tests REUSE_FROM bipo_pch)
    catch_discover_tests(bipo_tests TEST_PREFIX "bipo/" PROPERTIES SKIP_RETURN_CODE ${BIPO_SKIP_CODE})
  endif()
endif()

# App tests: each tests/apps/*.cmake adds CTest cases that run the tools (bipo_app_test()).
function(bipo_app_test name)
  cmake_parse_arguments(ARG "WILL_FAIL" "PASS_REGEX;FAIL_REGEX" "COMMAND" ${ARGN})
  # A case that runs a tool this build does not make (the LibTorch tools under
  # -DBIPO_WITH_TORCH=OFF) is skipped (exit 77), not failed. Scripts say `need TOOL...` instead.
  list(GET ARG_COMMAND 0 _tool)
  if(EXISTS ${PROJECT_SOURCE_DIR}/apps/${_tool}/CMakeLists.txt AND NOT TARGET ${_tool})
    set(ARG_COMMAND sh -c "echo 'SKIPPED: ${_tool} is not built' && exit 77")
    set(ARG_WILL_FAIL OFF)
    set(ARG_PASS_REGEX)
    set(ARG_FAIL_REGEX)
  endif()
  add_test(NAME app/${name} COMMAND ${ARG_COMMAND} WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(app/${name} PROPERTIES SKIP_RETURN_CODE ${BIPO_SKIP_CODE}
    ENVIRONMENT "PATH=${PROJECT_BINARY_DIR}/bin:$ENV{PATH};BIPO_SOURCE_DIR=${PROJECT_SOURCE_DIR};BIPO_TEST_DATA_DEFAULT=${BIPO_TEST_DATA_DEFAULT};BIPO_ASAN=${BIPO_SANITIZE}")
  if(ARG_WILL_FAIL)
    set_tests_properties(app/${name} PROPERTIES WILL_FAIL TRUE)
  endif()
  if(ARG_PASS_REGEX)
    set_tests_properties(app/${name} PROPERTIES PASS_REGULAR_EXPRESSION "${ARG_PASS_REGEX}")
  endif()
  if(ARG_FAIL_REGEX)
    set_tests_properties(app/${name} PROPERTIES FAIL_REGULAR_EXPRESSION "${ARG_FAIL_REGEX}")
  endif()
endfunction()
if(BIPO_BUILD_APPS)
  file(GLOB APP_TEST_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/*.cmake)
  foreach(f ${APP_TEST_FILES})
    include(${f})
  endforeach()
endif()

# The renderer (motion_render, OpenCV) has its own test binary.
file(GLOB RENDER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*_test.cpp)
if(RENDER_TEST_SOURCES)
  add_executable(render_tests ${RENDER_TEST_SOURCES})
  target_link_libraries(render_tests PRIVATE test_common motion_render opencv_core
    opencv_imgcodecs opencv_videoio)
  target_include_directories(render_tests SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  catch_discover_tests(render_tests TEST_PREFIX "render/" PROPERTIES SKIP_RETURN_CODE ${BIPO_SKIP_CODE})
endif()

# Installing: a temporary prefix used by a project of its own (tests/install/).
add_subdirectory(install)
