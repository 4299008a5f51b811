bipo_add_app(motion-mirror)
