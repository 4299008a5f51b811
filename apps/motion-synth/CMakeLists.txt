bipo_add_app(motion-synth)
