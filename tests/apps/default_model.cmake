# The shipped default model (models/): the README's main command, deterministic, and an edit of a
# clip through the default tokenizer. Skipped (77) only where models/bipo.safetensors is absent.
if(TARGET motion-generate AND TARGET motion-render AND TARGET motion-edit AND TARGET motion-synth)
  set(_dm ${PROJECT_BINARY_DIR}/tmp/default_model)
  bipo_app_test(default_model/readme_command COMMAND sh -ec "
    test -f ${PROJECT_SOURCE_DIR}/models/bipo.safetensors || exit 77
    rm -rf ${_dm}/gen && mkdir -p ${_dm}/gen
    motion-generate --text 'a person waves with the left hand' --seed 1 | motion-render --frames 4 --size 160x160 -o ${_dm}/gen/wave.png
    test -s ${_dm}/gen/wave.png
    motion-generate --text 'a person waves with the left hand' --seed 1 -o ${_dm}/gen/a.bipo
    motion-generate --text 'a person waves with the left hand' --seed 1 -o ${_dm}/gen/b.bipo
    cmp ${_dm}/gen/a.bipo ${_dm}/gen/b.bipo
    motion-info ${_dm}/gen/a.bipo"
    PASS_REGEX "features +float32 +\\([0-9]+, 263\\)")
  bipo_app_test(default_model/edit_keeps_outside COMMAND sh -ec "
    test -f ${PROJECT_SOURCE_DIR}/models/bipo.safetensors || exit 77
    rm -rf ${_dm}/edit && mkdir -p ${_dm}/edit
    motion-synth --family walk --seconds 6 --seed 2 | motion-features -o ${_dm}/edit/walk.npy
    motion-edit ${_dm}/edit/walk.npy --inpaint --text 'a person jumps' --seed 1 -o ${_dm}/edit/e.npy
    cmp -n 20000 ${_dm}/edit/walk.npy ${_dm}/edit/e.npy
    cmp -s ${_dm}/edit/walk.npy ${_dm}/edit/e.npy && exit 1 || true
    echo edit-ok"
    PASS_REGEX "edit-ok")
  # Decoded bones stretch; the projection (motion-joints --bone-lengths clip, on by default in
  # motion-render and motion-export) leaves no spread, and the render and a BVH with pinned feet change.
  bipo_app_test(default_model/bone_lengths COMMAND sh -ec "
    test -f ${PROJECT_SOURCE_DIR}/models/bipo.safetensors || exit 77
    rm -rf ${_dm}/bones && mkdir -p ${_dm}/bones && cd ${_dm}/bones
    motion-generate --text 'a person jogs forward' --seed 1 -o jog.bipo
    motion-info jog.bipo --bones
    motion-joints jog.bipo --bone-lengths clip | motion-info --bones
    motion-render jog.bipo --frames 4 --size 160x160 -o a.png
    motion-render jog.bipo --frames 4 --size 160x160 --bone-lengths off -o b.png
    cmp -s a.png b.png && exit 1 || true
    motion-export jog.bipo --fix-feet -o a.bvh
    motion-export jog.bipo --fix-feet --bone-lengths off -o b.bvh
    cmp -s a.bvh b.bvh && exit 1 || true
    echo bones-ok"
    PASS_REGEX "features .* bone std/mean 0\\.[0-9]+ \\(worst 0\\.(0[1-9]|[1-9])[0-9]*, [a-z_]+\\).*joints .* bone std/mean 0\\.0000 \\(worst 0\\.0000, .*bones-ok")
endif()
