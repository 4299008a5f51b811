bipo_add_app(motion-humanml3d)
