# `cmake --install`: libmotion and libbipo with their public headers and a CMake package
# (find_package(bipo_motion): bipo_motion::motion, bipo_motion::bipo), a pkg-config file for
# libmotion, the motion-* tools (bipo_add_app) and the shipped models.
#
#   <prefix>/lib/libmotion.a, libbipo.a               (COMPONENT libraries)
#   <prefix>/include/motion/..., bipo/...
#   <prefix>/lib/cmake/bipo_motion/                   bipo_motionConfig.cmake, ...Version, targets
#   <prefix>/lib/pkgconfig/libmotion.pc
#   <prefix>/bin/motion-*                             (COMPONENT apps)
#   <prefix>/share/bipo-motion/models/                (COMPONENT models; BIPO_INSTALL_MODELSDIR)
include(CMakePackageConfigHelpers)

set(BIPO_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/bipo_motion CACHE STRING
    "Where `cmake --install` puts bipo_motionConfig.cmake, relative to the prefix")

set(_bipo_export_targets motion)
if(BIPO_WITH_TORCH)
  list(APPEND _bipo_export_targets bipo)
endif()
install(TARGETS ${_bipo_export_targets} EXPORT bipo_motionTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT libraries
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/libmotion/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
  COMPONENT libraries)
if(BIPO_WITH_TORCH)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/libbipo/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
    COMPONENT libraries)
endif()
install(EXPORT bipo_motionTargets NAMESPACE bipo_motion:: DESTINATION ${BIPO_INSTALL_CMAKEDIR}
  COMPONENT libraries)

set(BIPO_PACKAGE_WITH_TORCH ${BIPO_WITH_TORCH})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/bipo_motionConfig.cmake.in
  ${PROJECT_BINARY_DIR}/bipo_motionConfig.cmake
  INSTALL_DESTINATION ${BIPO_INSTALL_CMAKEDIR}
  PATH_VARS BIPO_INSTALL_MODELSDIR)
# 0.x: a minor version may break the API, so only the same major.minor is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/bipo_motionConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/bipo_motionConfig.cmake
              ${PROJECT_BINARY_DIR}/bipo_motionConfigVersion.cmake
  DESTINATION ${BIPO_INSTALL_CMAKEDIR} COMPONENT libraries)

# pkg-config: libmotion is static, so its own dependencies are in Libs (absolute paths where
# the library sits outside the linker's path, as Debian's HDF5 does).
set(_pc_libs "")
foreach(lib ${HDF5_C_LIBRARIES} ${ZLIB_LIBRARIES} ${ICU_LIBRARIES})
  if(lib MATCHES "^/")
    string(APPEND _pc_libs " ${lib}")
  elseif(lib MATCHES "^-")
    string(APPEND _pc_libs " ${lib}")
  else()
    string(APPEND _pc_libs " -l${lib}")
  endif()
endforeach()
set(BIPO_PC_PRIVATE_LIBS "${_pc_libs} -pthread")
if(BIPO_SANITIZE)
  string(APPEND BIPO_PC_PRIVATE_LIBS " -fsanitize=address,undefined")  # an instrumented libmotion.a
endif()
# The prefix relative to the .pc file, so that a moved prefix still works.
file(RELATIVE_PATH BIPO_PC_PREFIX_FROM_PC "${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR}/pkgconfig"
     "${CMAKE_INSTALL_PREFIX}")
string(REGEX REPLACE "/$" "" BIPO_PC_PREFIX_FROM_PC "${BIPO_PC_PREFIX_FROM_PC}")
configure_file(${PROJECT_SOURCE_DIR}/cmake/libmotion.pc.in ${PROJECT_BINARY_DIR}/libmotion.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/libmotion.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig
  COMPONENT libraries)

install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${BIPO_INSTALL_MODELSDIR} COMPONENT models)
