# Needs motion::Loader (libmotion/src/loader.cpp, the data issue); skipped until it is built.
if(EXISTS ${PROJECT_SOURCE_DIR}/libmotion/src/loader.cpp)
  bipo_add_app(motion-train-vq TRAIN)
else()
  message(STATUS "motion-train-vq: skipped, motion::Loader is not implemented yet")
endif()
