#!/bin/sh
# App test cases of motion-render: sh motion-render.sh CASE (run by CTest from the build folder
# with build/bin on PATH). Exit 0 = pass, 77 = skipped (no data or no ffprobe), else fail.
set -u
case_name=$1
data=${BIPO_TEST_DATA:-${BIPO_TEST_DATA_DEFAULT:-../shared/data}}/humanml3d-samples
tmp=$PWD/tmp/app-motion-render-$case_name
rm -rf "$tmp" && mkdir -p "$tmp" || exit 1
cd "$tmp" || exit 1

fail() { echo "FAIL: $*" >&2; exit 1; }
need_data() { [ -f "$data/new_joints/012314.npy" ] || { echo "SKIPPED: no $data" >&2; exit 77; }; }
# expect_error REGEX CMD...: CMD fails with a one-line "motion-render: error: ..." matching REGEX.
expect_error() {
  regex=$1; shift
  if "$@" >out.txt 2>err.txt; then fail "'$*' succeeded"; fi
  cat err.txt >&2
  [ "$(wc -l <err.txt)" -eq 1 ] || fail "expected one line on stderr"
  grep -qF -- "$regex" err.txt && grep -q "^motion-render: error: " err.txt ||
    fail "stderr does not hold '$regex'"
  [ ! -s out.txt ] || fail "wrote to stdout"
}
# npy_f32 FILE SHAPE BYTES_CMD: a float32 .npy with the given shape, data from BYTES_CMD.
npy_f32() {
  hdr="{'descr': '<f4', 'fortran_order': False, 'shape': $2, }"
  while [ $(( (10 + ${#hdr} + 1) % 64 )) -ne 0 ]; do hdr="$hdr "; done
  len=$(( ${#hdr} + 1 ))
  { printf '\223NUMPY\001\000'
    printf "\\$(printf %03o $((len % 256)))\\$(printf %03o $((len / 256)))"
    printf '%s\n' "$hdr"; eval "$3"; } >"$1"
}
probe() {  # codec,width,height,frames of the first video stream
  ffprobe -v error -select_streams v:0 -count_frames \
    -show_entries stream=codec_name,width,height,nb_read_frames -of csv=p=0 "$1"
}
need_ffprobe() { command -v ffprobe >/dev/null || { echo "SKIPPED: no ffprobe" >&2; exit 77; }; }

case $case_name in
  help)
    motion-render --help >out.txt || fail "--help failed"
    grep -q "Example:" out.txt && grep -q "motion-render .*-o clip.mp4" out.txt || fail "no example"
    ;;
  missing-input)
    expect_error "'nope.npy': no such file" motion-render nope.npy -o out.mp4
    [ ! -e out.mp4 ] || fail "left out.mp4"
    ;;
  bad-flags)
    need_data
    in=$data/new_joints/012314.npy
    expect_error "render size 481x480: width and height must be even" \
      motion-render "$in" --size 481x480 -o out.mp4
    expect_error "bad size '480': expected WIDTHxHEIGHT" motion-render "$in" --size 480 -o out.mp4
    expect_error "bad grid '0x2'" motion-render "$in" --grid 0x2 -o out.mp4
    expect_error "unknown camera mode 'orbit'" motion-render "$in" --camera orbit -o out.mp4
    expect_error "--frames" motion-render "$in" --frames many -o out.png
    expect_error "The following argument was not expected: --bogus" \
      motion-render "$in" --bogus -o out.png
    [ ! -e out.mp4 ] && [ ! -e out.png ] || fail "left an output"
    ;;
  unknown-extension)
    need_data
    expect_error "'out.avi': unknown output extension '.avi' (expected .mp4 or .png)" \
      motion-render "$data/new_joints/012314.npy" -o out.avi
    [ ! -e out.avi ] || fail "left out.avi"
    ;;
  bad-shape)
    npy_f32 bad.npy "(4, 21, 2)" "head -c 672 /dev/zero"
    expect_error "got (4, 21, 2)" \
      motion-render bad.npy -o out.mp4
    [ ! -e out.mp4 ] || fail "left out.mp4"
    ;;
  nan)
    # (2, 22, 3) zeros with one NaN at frame 1, joint 3, y.
    npy_f32 nan.npy "(2, 22, 3)" \
      "head -c 304 /dev/zero; printf '\\000\\000\\300\\177'; head -c 220 /dev/zero"
    echo old >out.mp4
    expect_error "joint value nan at frame 1, joint 3, axis y" motion-render nan.npy -o out.mp4
    [ "$(cat out.mp4)" = old ] || fail "changed out.mp4"
    ;;
  joints-mp4)
    need_data; need_ffprobe
    motion-render "$data/new_joints/012314.npy" --size 160x120 --caption "a person walks" \
      -o a.mp4 || fail "render failed"
    [ "$(probe a.mp4)" = "h264,160,120,170" ] || fail "probe: $(probe a.mp4)"
    if ls -a | grep -q '\.tmp\.'; then fail "left a temporary file"; fi
    ;;
  features-mp4)
    need_data; need_ffprobe
    motion-render "$data/new_joint_vecs/M010655.npy" --size 160x120 --fps 30 -o f.mp4 ||
      fail "render failed"
    [ "$(probe f.mp4)" = "h264,160,120,128" ] || fail "probe: $(probe f.mp4)"
    ffprobe -v error -select_streams v:0 -show_entries stream=r_frame_rate -of csv=p=0 f.mp4 |
      grep -qx "30/1" || fail "fps is not 30"
    ;;
  grid-mp4)
    need_data; need_ffprobe
    motion-render "$data/new_joints/012314.npy" "$data/new_joints/011673.npy" \
      "$data/new_joints/M010655.npy" --grid 1x3 --size 160x120 -o g.mp4 || fail "render failed"
    [ "$(probe g.mp4)" = "h264,480,120,199" ] || fail "probe: $(probe g.mp4)"
    ;;
  png)
    need_data; need_ffprobe
    motion-render "$data/new_joints/012314.npy" "$data/new_joints/011673.npy" --frames 3 \
      --size 160x120 -o s.png || fail "render failed"
    dims=$(ffprobe -v error -show_entries stream=codec_name,width,height -of csv=p=0 s.png)
    [ "$dims" = "png,480,240" ] || fail "png: $dims"
    ;;
  synth-walk)
    # No shared data needed: a synthetic walk from motion-synth, through stdin too.
    need_ffprobe
    motion-synth --family walk --seconds 2 --seed 1 -o walk.npy || fail "motion-synth failed"
    n=$(head -c 200 walk.npy | LC_ALL=C tr -cd '[:print:]' |
      LC_ALL=C sed -n "s/.*'shape': (\([0-9]*\),.*/\1/p")
    [ -n "$n" ] || fail "cannot read the frame count of walk.npy"
    motion-render walk.npy --size 160x120 -o walk.mp4 || fail "render failed"
    [ "$(probe walk.mp4)" = "h264,160,120,$n" ] || fail "probe: $(probe walk.mp4), want $n frames"
    motion-render - --size 160x120 -o stdin.mp4 <walk.npy || fail "render from stdin failed"
    [ "$(probe stdin.mp4)" = "h264,160,120,$n" ] || fail "probe: $(probe stdin.mp4)"
    ;;
  synth-dataset)
    # A dataset folder: captions from texts/, --limit, the automatic 2x2 grid.
    need_ffprobe
    motion-synth -o syn --small -q || fail "motion-synth failed"
    motion-render syn --limit 4 --size 160x120 -o grid.mp4 || fail "render failed"
    probe grid.mp4 | grep -q "^h264,320,240," || fail "probe: $(probe grid.mp4)"
    motion-render syn --limit 3 --frames 4 --size 160x120 -o sheet.png || fail "png failed"
    dims=$(ffprobe -v error -show_entries stream=width,height -of csv=p=0 sheet.png)
    [ "$dims" = "640,360" ] || fail "png: $dims"
    ;;
  bone-lengths)
    # The left wrist (a leaf) of a synthetic walk stretched 1.6x in the first third of the frames:
    # by default every bone gets its median length (the unstretched one), so the render changes.
    need_ffprobe
    py=
    for p in python3 /usr/bin/python3; do
      if "$p" -c 'import numpy' 2>/dev/null; then py=$p; break; fi
    done
    [ -n "$py" ] || { echo "SKIPPED: no python3 with numpy" >&2; exit 77; }
    motion-synth --family walk --seconds 2 --seed 1 -o walk.npy || fail "motion-synth failed"
    "$py" -c "import numpy as np
j = np.load('walk.npy'); s = j.copy(); n = len(j) // 3
s[:n, 20] = j[:n, 18] + 1.6 * (j[:n, 20] - j[:n, 18])
np.save('stretched.npy', s)" || fail "$py failed"
    motion-render stretched.npy --frames 3 --size 160x120 -o s_clip.png || fail "render failed"
    motion-render stretched.npy --frames 3 --size 160x120 --bone-lengths off -o s_off.png || fail "render failed"
    if cmp -s s_clip.png s_off.png; then fail "--bone-lengths clip drew the stretch"; fi
    expect_error "--bone-lengths: median not in {clip,skeleton,off}" \
      motion-render walk.npy --bone-lengths median -o x.png
    motion-render --help | grep -q -- "--bone-lengths MODE" || fail "--help lacks --bone-lengths"
    ;;
  *) fail "unknown case $case_name" ;;
esac
echo "ok: $case_name"
