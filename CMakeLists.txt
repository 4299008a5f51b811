cmake_minimum_required(VERSION 3.18)
project(bipo_motion VERSION 0.1.0 LANGUAGES CXX C)

set(BIPO_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(BIPO_TOP_LEVEL ON)
endif()

option(BIPO_BUILD_TESTS "Build the Catch2 tests" ${BIPO_TOP_LEVEL})
option(BIPO_BUILD_APPS "Build the motion-* command line tools" ON)
option(BIPO_BUILD_BENCH "Build the benchmarks under bench/" ${BIPO_TOP_LEVEL})
option(BIPO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BIPO_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(BIPO_WITH_TORCH "Build libbipo (needs LibTorch)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# Position-independent code stays at the compiler default (PIE on Debian) for every target, so
# that the torch precompiled header of bipo_pch is valid in the apps and tests that reuse it.
set(CMAKE_POSITION_INDEPENDENT_CODE OFF)

# The Python module (python/, `import bipo_motion`) is on by default when pybind11 and the
# Python development files are there. The system interpreter is preferred over whatever
# `python3` comes first on PATH, because Debian's pybind11 and NumPy belong to it.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 3.7 QUIET COMPONENTS Interpreter Development.Module)
if(Python3_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
set(BIPO_PYTHON_DEFAULT OFF)
if(Python3_FOUND AND pybind11_FOUND)
  set(BIPO_PYTHON_DEFAULT ON)
endif()
option(BIPO_BUILD_PYTHON "Build the Python module bipo_motion (pybind11)" ${BIPO_PYTHON_DEFAULT})
if(BIPO_BUILD_PYTHON)
  if(NOT (Python3_FOUND AND pybind11_FOUND))
    message(FATAL_ERROR "BIPO_BUILD_PYTHON needs pybind11 (pybind11-dev) and Python3 Development")
  endif()
  # An extension module is a shared object, so everything it links must be PIC. Compiling
  # every target with -fPIC (instead of a second PIC copy of each library) costs no extra
  # compile time and keeps one flag set, so the torch PCH still matches in every reuser.
  add_compile_options(-fPIC)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

add_compile_options(-Wall -Wextra)
if(BIPO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(BIPO_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "BIPO_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # UBSan findings abort too, so that the fuzzer saves the input (-fno-sanitize-recover).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  # libFuzzer convention: lets parsers skip checksums that a fuzzer cannot forge.
  add_compile_definitions(FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(BipoHelpers)
# Installed layout (cmake/BipoInstall.cmake): the shipped models go to <prefix>/share/bipo-motion/models,
# where the installed tools find them relative to their own location (bipo/model_paths.h).
set(BIPO_INSTALL_MODELSDIR ${CMAKE_INSTALL_DATADIR}/bipo-motion/models)
set(BIPO_INSTALL_FULL_MODELSDIR ${CMAKE_INSTALL_PREFIX}/${BIPO_INSTALL_MODELSDIR})
# Installed tools keep the run paths of libraries outside the system folders (a LibTorch
# unpacked somewhere, for instance).
if(NOT DEFINED CMAKE_INSTALL_RPATH_USE_LINK_PATH)
  set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(ZLIB REQUIRED)
# ICU: Unicode normalization, case mapping and character classes for libmotion's CLIP tokenizer.
find_package(ICU REQUIRED COMPONENTS uc data)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Threads REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio imgcodecs)
if(BIPO_WITH_TORCH)
  find_package(Torch REQUIRED)
endif()

# Where the tests find the shared golden data unless $BIPO_TEST_DATA says otherwise.
set(BIPO_TEST_DATA_DEFAULT "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Default location of the shared test data")

add_subdirectory(libmotion)
if(BIPO_WITH_TORCH)
  add_subdirectory(libbipo)
endif()
if(BIPO_BUILD_APPS)
  add_subdirectory(apps)
endif()
include(BipoInstall)
if(BIPO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BIPO_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(BIPO_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(BIPO_FUZZ)
  add_subdirectory(fuzz)
endif()

message(STATUS "")
message(STATUS "bipo-motion ${PROJECT_VERSION} configuration")
message(STATUS "  build type      : ${CMAKE_BUILD_TYPE}")
message(STATUS "  compiler        : ${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}")
message(STATUS "  libbipo (torch) : ${BIPO_WITH_TORCH} ${Torch_VERSION}")
message(STATUS "  apps            : ${BIPO_BUILD_APPS}")
message(STATUS "  python module   : ${BIPO_BUILD_PYTHON} ${Python3_EXECUTABLE}")
message(STATUS "  tests           : ${BIPO_BUILD_TESTS}")
message(STATUS "  bench           : ${BIPO_BUILD_BENCH}")
message(STATUS "  sanitizers      : ${BIPO_SANITIZE}")
message(STATUS "  fuzz targets    : ${BIPO_FUZZ}")
message(STATUS "  test data       : ${BIPO_TEST_DATA_DEFAULT} (override with $BIPO_TEST_DATA)")
message(STATUS "  install prefix  : ${CMAKE_INSTALL_PREFIX} (models: ${BIPO_INSTALL_MODELSDIR})")
message(STATUS "")
