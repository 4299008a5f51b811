#!/bin/sh
# CTest install/downstream: `cmake --install` of this build into a temporary prefix, then
#   1. the prefix holds the libraries, headers, CMake package, pkg-config file, tools, models;
#   2. tests/install/downstream configures with find_package(bipo_motion), builds and runs;
#   3. a program built with `pkg-config --cflags --libs libmotion` builds and runs;
#   4. the installed motion-generate runs from another folder without --model or
#      $BIPO_MODELS_DIR, and a moved copy of the tools looks in its own prefix's models folder.
# Usage: install_test.sh BUILD_DIR SOURCE_DIR CMAKE GENERATOR CXX LIBDIR BINDIR MODELSDIR [Torch_DIR]
set -eu
build=$1 src=$2 cmake=$3 gen=$4 cxx=$5 libdir=$6 bindir=$7 modelsdir=$8 torch_dir=${9:-}
t=$build/tmp/install_test
rm -rf "$t" && mkdir -p "$t"
p=$t/prefix

"$cmake" --install "$build" --prefix "$p" > "$t/install.log"
for f in "$libdir/libmotion.a" include/motion/core/skeleton.h include/motion/interchange/smpl_export.h \
         "$libdir/cmake/bipo_motion/bipo_motionConfig.cmake" \
         "$libdir/cmake/bipo_motion/bipo_motionConfigVersion.cmake" \
         "$libdir/cmake/bipo_motion/bipo_motionTargets.cmake" "$libdir/pkgconfig/libmotion.pc" \
         "$bindir/motion-export" "$modelsdir/bipo.safetensors" "$modelsdir/tokenizer.tok"; do
  test -e "$p/$f" || { echo "install_test: '$p/$f' is missing after cmake --install"; exit 1; }
done
echo "install: ok"

extra=""
if [ -n "$torch_dir" ]; then extra="-DTorch_DIR=$torch_dir"; fi
if ! "$cmake" -S "$src/tests/install/downstream" -B "$t/downstream" -G "$gen" -DCMAKE_BUILD_TYPE=Release \
     -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_PREFIX_PATH="$p" $extra > "$t/configure.log" 2>&1; then
  cat "$t/configure.log"; exit 1
fi
grep -o "bipo_motion 0[^ ]* from [^ ]*" "$t/configure.log"
if ! "$cmake" --build "$t/downstream" > "$t/build.log" 2>&1; then cat "$t/build.log"; exit 1; fi
(cd "$t" && env -u BIPO_MODELS_DIR ./downstream/downstream)

pc="env PKG_CONFIG_PATH=$p/$libdir/pkgconfig pkg-config"
$pc --cflags libmotion | grep -q -- "-I$p/$libdir/pkgconfig/.*include\|-I$p/include" ||
  { echo "install_test: pkg-config --cflags libmotion: $($pc --cflags libmotion)"; exit 1; }
# shellcheck disable=SC2046
"$cxx" -std=c++17 -O1 "$src/tests/install/downstream/pc_main.cpp" $($pc --cflags --libs libmotion) -o "$t/pc_main"
"$t/pc_main" "$t/pc.npy"

if [ -x "$p/$bindir/motion-generate" ]; then
  mkdir -p "$t/elsewhere"
  (cd "$t/elsewhere" && env -u BIPO_MODELS_DIR "$p/$bindir/motion-generate" --text 'a person walks forward' \
     --seed 1 -o walk.bipo && "$p/$bindir/motion-info" walk.bipo | grep -E "features +float32")
  mkdir -p "$t/moved/$bindir" "$t/moved/$modelsdir"
  cp "$p/$bindir/motion-generate" "$t/moved/$bindir/"
  (cd "$t/elsewhere" && env -u BIPO_MODELS_DIR "$t/moved/$bindir/motion-generate" --text 'a person walks' \
     -o moved.bipo 2>&1 || true) | sed "s|$t|<tmp>|g"
fi
rm -rf "$p" "$t/moved"  # 70 MB of copies; the logs stay
echo "install_test: ok"
