# bipo_motion: the Python module (pybind11) over motion, motion_render and, with LibTorch, bipo.
# It lands in build/python/ (PYTHONPATH=build/python) and installs into the interpreter's
# platform site-packages below CMAKE_INSTALL_PREFIX (BIPO_PYTHON_INSTALL_DIR).
file(GLOB BIPO_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT BIPO_WITH_TORCH)
  list(FILTER BIPO_PYTHON_SOURCES EXCLUDE REGEX "/bind_model\\.cpp$")
endif()
pybind11_add_module(bipo_motion MODULE NO_EXTRAS ${BIPO_PYTHON_SOURCES})
target_link_libraries(bipo_motion PRIVATE motion motion_render)
if(BIPO_WITH_TORCH)
  target_link_libraries(bipo_motion PRIVATE bipo)
  target_compile_definitions(bipo_motion PRIVATE BIPO_PYTHON_HAS_MODEL=1)
else()
  target_compile_definitions(bipo_motion PRIVATE BIPO_PYTHON_HAS_MODEL=0)
endif()
target_compile_definitions(bipo_motion PRIVATE BIPO_VERSION="${PROJECT_VERSION}")
set_target_properties(bipo_motion PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# site-packages relative to the prefix: the interpreter's own platlib when it lies below
# CMAKE_INSTALL_PREFIX (Debian: /usr/local/lib/python3.X/dist-packages), else the
# posix_prefix layout (lib/python3.X/site-packages) below whatever prefix is used.
if(NOT DEFINED BIPO_PYTHON_INSTALL_DIR)
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c "import sys, sysconfig
p, pre = sysconfig.get_path('platlib'), sys.argv[1].rstrip('/') + '/'
if not p.startswith(pre):
    p = sysconfig.get_path('platlib', 'posix_prefix', vars={'platbase': pre, 'base': pre})
print(p[len(pre):])" "${CMAKE_INSTALL_PREFIX}"
    OUTPUT_VARIABLE _bipo_platlib OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(BIPO_PYTHON_INSTALL_DIR "${_bipo_platlib}" CACHE STRING
      "Where `cmake --install` puts bipo_motion, relative to CMAKE_INSTALL_PREFIX")
endif()
install(TARGETS bipo_motion LIBRARY DESTINATION ${BIPO_PYTHON_INSTALL_DIR})

# One CTest case per test file, run by the interpreter the module was built for. They compare
# against the motion-* tools in build/bin and skip (77) without the shared test data.
if(BIPO_BUILD_TESTS)
  file(GLOB BIPO_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  if(NOT BIPO_WITH_TORCH)
    list(FILTER BIPO_PYTHON_TESTS EXCLUDE REGEX "/test_model\\.py$")
  endif()
  foreach(t ${BIPO_PYTHON_TESTS})
    get_filename_component(name ${t} NAME_WE)
    add_test(NAME python/${name} COMMAND ${Python3_EXECUTABLE} ${t} WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
    set_tests_properties(python/${name} PROPERTIES SKIP_RETURN_CODE 77 ENVIRONMENT
      "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};BIPO_BIN_DIR=${PROJECT_BINARY_DIR}/bin;BIPO_TEST_DATA_DEFAULT=${BIPO_TEST_DATA_DEFAULT}")
  endforeach()
endif()
