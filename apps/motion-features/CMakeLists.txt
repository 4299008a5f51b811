bipo_add_app(motion-features)
