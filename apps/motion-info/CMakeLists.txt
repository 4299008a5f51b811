bipo_add_app(motion-info)
