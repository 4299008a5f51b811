bipo_add_app(motion-text TORCH)
