file(GLOB_RECURSE MOTION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(motion STATIC ${MOTION_SOURCES})
target_include_directories(motion PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(motion PUBLIC Eigen3::Eigen fmt::fmt PRIVATE ZLIB::ZLIB ${HDF5_C_LIBRARIES} Threads::Threads ICU::uc ICU::data)
target_include_directories(motion PRIVATE ${HDF5_C_INCLUDE_DIRS})
if(BIPO_SANITIZE)
  # An instrumented static library: whatever links it, an installed package's consumer included,
  # needs the sanitizer runtimes (install/downstream under -DBIPO_SANITIZE=ON).
  target_link_options(motion INTERFACE -fsanitize=address,undefined)
endif()
add_subdirectory(render)
