bipo_add_app(motion-detokenize TORCH)
