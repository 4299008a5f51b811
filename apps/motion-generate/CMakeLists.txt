bipo_add_app(motion-generate TORCH)
