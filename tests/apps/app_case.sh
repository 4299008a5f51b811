#!/bin/sh
# One app test case, run by CTest (tests/apps/*.cmake):
#   app_case.sh ok   'SCRIPT'          SCRIPT must succeed.
#   app_case.sh fail 'WANT' 'SCRIPT'   SCRIPT must fail with exactly one stderr line that
#                                      contains WANT, and leave no $TMP/out* file behind.
# SCRIPT runs under `sh -e` with $DATA (the shared data folder), $FIX (tests/data/apps),
# $VER (tests/data/versioning) and $TMP (a fresh folder). A SCRIPT that uses $DATA is skipped
# (exit 77) when the shared data is absent. `need TOOL...` skips it when a tool is not built.
mode=$1
if [ "$mode" = fail ]; then want=$2; script=$3; else script=$2; fi
DATA=${BIPO_TEST_DATA:-$BIPO_TEST_DATA_DEFAULT}
FIX=$BIPO_SOURCE_DIR/tests/data/apps
VER=$BIPO_SOURCE_DIR/tests/data/versioning
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
export DATA FIX VER TMP
case $script in
  *'$DATA'*) [ -d "$DATA/humanml3d-samples" ] || { echo "SKIPPED: no shared data at $DATA"; exit 77; } ;;
esac

# `need TOOL...` in a SCRIPT skips the case (exit 77) when a tool is not built.
script='need() { for t in "$@"; do command -v "$t" >/dev/null || { echo "SKIPPED: $t is not built"; exit 77; }; done; }
'"$script"

if [ "$mode" = ok ]; then
  sh -ec "$script"
  exit $?
fi

# An empty stdin (not /dev/null, which a broken container may have turned into a plain file).
printf '' | sh -ec "$script" >"$TMP/.stdout" 2>"$TMP/.stderr"
rc=$?
if [ $rc -eq 77 ] && grep -q '^SKIPPED:' "$TMP/.stdout"; then cat "$TMP/.stdout"; exit 77; fi
cat "$TMP/.stderr"
if [ $rc -eq 0 ]; then echo "FAIL: expected a non-zero exit"; exit 1; fi
n=$(wc -l <"$TMP/.stderr")
if [ "$n" -ne 1 ]; then echo "FAIL: expected exactly one line on stderr, got $n"; exit 1; fi
if ! grep -qF -- "$want" "$TMP/.stderr"; then echo "FAIL: stderr lacks: $want"; exit 1; fi
if ls "$TMP"/out* >/dev/null 2>&1; then echo "FAIL: partial output left: $(ls "$TMP"/out*)"; exit 1; fi
exit 0
