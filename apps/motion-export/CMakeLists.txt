bipo_add_app(motion-export)
