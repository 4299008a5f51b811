bipo_add_app(motion-fix-feet)
