bipo_add_app(motion-pack)
