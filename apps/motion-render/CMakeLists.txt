bipo_add_app(motion-render)
target_link_libraries(motion-render PRIVATE motion_render)
