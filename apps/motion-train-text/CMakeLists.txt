bipo_add_app(motion-train-text TRAIN)
