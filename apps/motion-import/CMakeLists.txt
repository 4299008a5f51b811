bipo_add_app(motion-import)
