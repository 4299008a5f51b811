# libbipo: inference. Every translation unit here may include torch; the PCH keeps that cheap.
file(GLOB BIPO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(bipo STATIC ${BIPO_SOURCES})
target_include_directories(bipo PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                       $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(bipo PUBLIC motion ${TORCH_LIBRARIES} fmt::fmt)
# c10d (bipo/dist.h) is in libtorch_cpu; its Gloo headers come from libgloo-dev.
find_library(BIPO_GLOO_LIBRARY gloo)
if(BIPO_GLOO_LIBRARY)
  target_link_libraries(bipo PRIVATE ${BIPO_GLOO_LIBRARY})
endif()
target_compile_options(bipo PUBLIC -Wno-unused-parameter)
target_precompile_headers(bipo PRIVATE <torch/torch.h>)

# A tiny object library whose only job is to own the torch PCH that apps and tests reuse.
add_library(bipo_pch OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/pch/pch.cpp)
target_link_libraries(bipo_pch PUBLIC bipo)
target_precompile_headers(bipo_pch PRIVATE <torch/torch.h>)

# bipo_train: training code (losses, optimizers, data loading). Inference apps do not link it.
file(GLOB BIPO_TRAIN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/train/*.cpp)
if(BIPO_TRAIN_SOURCES)
  add_library(bipo_train STATIC ${BIPO_TRAIN_SOURCES})
  target_include_directories(bipo_train PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/train/include)
  target_link_libraries(bipo_train PUBLIC bipo PRIVATE ${OpenCV_LIBS})
  target_include_directories(bipo_train PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_precompile_headers(bipo_train REUSE_FROM bipo_pch)
endif()

# Where default_models_dir() (bipo/model_paths.h) looks unless $BIPO_MODELS_DIR is set: beside the
# running executable in the installed layout, this source tree's models/, the configured prefix.
# (A per-file definition, so that the library's precompiled header stays as it is.)
file(RELATIVE_PATH BIPO_MODELS_FROM_BIN "${CMAKE_INSTALL_FULL_BINDIR}" "${BIPO_INSTALL_FULL_MODELSDIR}")
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/model_paths.cpp PROPERTIES
  COMPILE_DEFINITIONS "BIPO_MODELS_DIR_DEFAULT=\"${PROJECT_SOURCE_DIR}/models\";BIPO_MODELS_DIR_FROM_EXE=\"${BIPO_MODELS_FROM_BIN}\";BIPO_MODELS_DIR_INSTALLED=\"${BIPO_INSTALL_FULL_MODELSDIR}\"")
