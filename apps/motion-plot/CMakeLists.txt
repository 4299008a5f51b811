bipo_add_app(motion-plot)
target_link_libraries(motion-plot PRIVATE motion_render)
