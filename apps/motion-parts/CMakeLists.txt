bipo_add_app(motion-parts)
