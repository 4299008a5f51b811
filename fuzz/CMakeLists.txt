# libFuzzer targets: fuzz/<name>_fuzz.cpp -> fuzz_<name>. Configure with clang and -DBIPO_FUZZ=ON.
# They link only libmotion's I/O sources (the parsers they test), which keeps the instrumented
# build small: see the configure line in fuzz/README.md.
set(FUZZ_MOTION_SOURCES core/array.cpp core/error.cpp io/file.cpp io/npy.cpp io/pickle.cpp core/record.cpp
    stream/record_stream.cpp stream/record_source.cpp data/dataset.cpp)
list(TRANSFORM FUZZ_MOTION_SOURCES PREPEND ${PROJECT_SOURCE_DIR}/libmotion/src/)
add_library(motion_io_fuzz STATIC ${FUZZ_MOTION_SOURCES})
target_include_directories(motion_io_fuzz PUBLIC ${PROJECT_SOURCE_DIR}/libmotion/include)
target_link_libraries(motion_io_fuzz PUBLIC fmt::fmt PRIVATE ZLIB::ZLIB)

file(GLOB FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(src ${FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX REPLACE "_fuzz$" "" name ${name})
  add_executable(fuzz_${name} ${src})
  target_link_libraries(fuzz_${name} PRIVATE motion_io_fuzz)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endforeach()
