bipo_add_app(motion-edit TORCH)
