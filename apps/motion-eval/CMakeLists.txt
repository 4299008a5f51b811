bipo_add_app(motion-eval TORCH)
