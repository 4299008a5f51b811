# motion-render: --help, bad input, and tiny happy paths (checked with ffprobe when present).
foreach(case help missing-input bad-flags unknown-extension bad-shape nan joints-mp4
        features-mp4 grid-mp4 png synth-walk synth-dataset bone-lengths)
  bipo_app_test(motion-render-${case}
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/apps/motion-render.sh ${case})
endforeach()
