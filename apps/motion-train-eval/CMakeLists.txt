bipo_add_app(motion-train-eval TRAIN)
