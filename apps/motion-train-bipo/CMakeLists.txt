bipo_add_app(motion-train-bipo TRAIN)
