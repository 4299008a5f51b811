#!/bin/sh
# full_disk.sh SIZE DIR WANT COMMAND...: runs COMMAND with a tmpfs of SIZE mounted at DIR, in a
# mount namespace of its own (the mount ends with it), and checks what a full disk must give:
# a non-zero exit, exactly one line on stderr that contains WANT, and nothing left in DIR (no
# partial file, no temporary file). Exit 77 where no tmpfs can be mounted (neither root nor user
# namespaces). COMMAND's stdout goes to /dev/null. $FULL_ALLOW, a grep -E pattern, names the
# paths (relative to DIR) that may stay, such as a trainer's run folder and its log. Used by
# tests/apps/faults.cmake.
size=$1 dir=$2 want=$3
shift 3
mkdir -p "$dir"
if [ "$(id -u)" = 0 ] && unshare -m true 2>/dev/null; then
  ns="unshare -m"
elif unshare -rm true 2>/dev/null; then
  ns="unshare -rm"
else
  echo "SKIPPED: cannot mount a tmpfs here (not root, no user namespaces)"
  exit 77
fi
exec $ns sh -c '
  size=$1 dir=$2 want=$3
  shift 3
  mount -t tmpfs -o size="$size" tmpfs "$dir" || { echo "SKIPPED: mount -t tmpfs failed"; exit 77; }
  rc=0
  "$@" >/dev/null 2>"$dir.err" || rc=$?
  cat "$dir.err"
  left=$(find "$dir" -mindepth 1 | sed "s|^$dir/||" | grep -vxE "${FULL_ALLOW:-^$}")
  umount "$dir"
  if [ $rc -eq 0 ]; then echo "FAIL: exit 0 on a full disk"; exit 1; fi
  if [ "$(wc -l <"$dir.err")" -ne 1 ]; then echo "FAIL: expected exactly one line on stderr"; exit 1; fi
  if ! grep -qF -- "$want" "$dir.err"; then echo "FAIL: stderr lacks: $want"; exit 1; fi
  if [ -n "$left" ]; then echo "FAIL: left on the full disk: $left"; exit 1; fi
  echo "full disk ($size): exit $rc, nothing left"
' sh "$size" "$dir" "$want" "$@"
