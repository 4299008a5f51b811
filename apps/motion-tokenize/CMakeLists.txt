bipo_add_app(motion-tokenize TORCH)
