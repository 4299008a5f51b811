bipo_add_app(motion-train-vq TRAIN)
