bipo_add_app(motion-stats)
