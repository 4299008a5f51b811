file(GLOB APP_COMMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
add_library(app_common STATIC ${APP_COMMON_SOURCES})
target_include_directories(app_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(app_common PUBLIC motion CLI11::CLI11 fmt::fmt)
target_compile_definitions(app_common PUBLIC BIPO_VERSION="${PROJECT_VERSION}"
  BIPO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# app_bipo: the flags and loading of the tools that run BiPO models (common/bipo/), over libbipo.
if(BIPO_WITH_TORCH)
  add_library(app_bipo STATIC ${CMAKE_CURRENT_SOURCE_DIR}/common/bipo/model_args.cpp)
  target_link_libraries(app_bipo PUBLIC app_common bipo)
  target_precompile_headers(app_bipo REUSE_FROM bipo_pch)
endif()

# Every apps/<name>/CMakeLists.txt calls bipo_add_app(<name> ...).
file(GLOB APP_DIRS LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/motion-*)
foreach(dir ${APP_DIRS})
  if(EXISTS ${dir}/CMakeLists.txt)
    get_filename_component(app ${dir} NAME)
    if(BIPO_WITH_TORCH OR NOT EXISTS ${dir}/NEEDS_TORCH)
      add_subdirectory(${dir})
    endif()
  endif()
endforeach()
