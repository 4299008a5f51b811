# motion_render: the headless renderer (OpenCV). A separate target so that `motion` stays
# OpenCV-free; only motion-render and the render tests link it.
file(GLOB MOTION_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(motion_render STATIC ${MOTION_RENDER_SOURCES})
target_include_directories(motion_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(motion_render PUBLIC motion PRIVATE opencv_core opencv_imgproc
  opencv_videoio opencv_imgcodecs fmt::fmt)
target_include_directories(motion_render SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
