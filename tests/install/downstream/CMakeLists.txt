# A project of its own that uses an installed bipo-motion (tests/install/install_test.sh):
#   cmake -S tests/install/downstream -B build-ds -DCMAKE_PREFIX_PATH=<prefix>
cmake_minimum_required(VERSION 3.18)
project(bipo_motion_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(bipo_motion 0.1 REQUIRED)
message(STATUS "bipo_motion ${bipo_motion_VERSION} from ${bipo_motion_DIR}, models ${BIPO_MOTION_MODELS_DIR}")

add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE bipo_motion::motion)
target_compile_definitions(downstream PRIVATE BIPO_MOTION_MODELS_DIR="${BIPO_MOTION_MODELS_DIR}")
if(TARGET bipo_motion::bipo)
  target_link_libraries(downstream PRIVATE bipo_motion::bipo)
  target_compile_definitions(downstream PRIVATE DOWNSTREAM_WITH_BIPO)
endif()
