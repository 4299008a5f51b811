bipo_add_app(motion-norm)
