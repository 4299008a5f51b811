file(GLOB_RECURSE MOTION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# ICU: Unicode normalization, case mapping and character classes for the CLIP tokenizer.
find_package(ICU REQUIRED COMPONENTS uc data)
add_library(motion STATIC ${MOTION_SOURCES})
target_include_directories(motion PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(motion PUBLIC Eigen3::Eigen fmt::fmt PRIVATE ZLIB::ZLIB ${HDF5_C_LIBRARIES} Threads::Threads ICU::uc ICU::data)
target_include_directories(motion PRIVATE ${HDF5_C_INCLUDE_DIRS})
add_subdirectory(render)
