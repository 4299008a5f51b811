# Helpers that corrupt a safetensors file (models, tokenizers, evaluators), sourced by the cases
# of tests/apps/faults_corrupt.cmake:
#   st_len FILE                the header length field (the first 8 bytes, little-endian)
#   set_len IN OUT N           IN with the header length field set to N
#   edit_header IN OUT SED     IN with its header JSON edited by a sed expression (and its length
#                              field updated to match)
#   flip IN OUT OFFSET         IN with the lowest bit of the byte at OFFSET flipped
#   refused WANT COMMAND...    COMMAND fails under the memory limit $VLIMIT (KiB of virtual
#                              memory, ulimit -v) with exactly one stderr line that contains WANT
#                              and no out-of-memory message, and writes no $TMP/out* file
#   loads COMMAND...           COMMAND succeeds under the same limit (the limit fits a normal load)
# Under AddressSanitizer (BIPO_ASAN=ON, the -DBIPO_SANITIZE=ON build), whose shadow memory alone
# exceeds any such ulimit -v, the limit is ASan's max_allocation_size_mb instead: one allocation
# over $VLIMIT stops the tool with an ASan report (several lines), which `refused` counts as a
# failure as it does an out-of-memory message.
st_len() { od -An -tu8 -N8 "$1" | tr -d ' '; }
le64() {
  v=$1 i=0
  while [ $i -lt 8 ]; do
    printf "\\$(printf %03o $((v & 255)))"
    v=$((v >> 8)) i=$((i + 1))
  done
}
set_len() { { le64 "$3"; tail -c +9 "$1"; } >"$2"; }
edit_header() {
  n=$(st_len "$1")
  head -c $((n + 8)) "$1" | tail -c "$n" | sed -e "$3" >"$2.h"
  { le64 "$(wc -c <"$2.h")"; cat "$2.h"; tail -c +$((n + 9)) "$1"; } >"$2"
  rm -f "$2.h"
}
flip() {
  b=$(od -An -tu1 -j "$3" -N1 "$1" | tr -d ' ')
  cp "$1" "$2"
  printf "\\$(printf %03o $((b ^ 1)))" | dd of="$2" bs=1 seek="$3" conv=notrunc 2>/dev/null
}
refused() {
  want=$1
  shift
  rc=0
  limited "$@" >/dev/null 2>"$TMP/refused.err" || rc=$?
  cat "$TMP/refused.err"
  if [ $rc -eq 0 ]; then echo "FAIL: accepted: $*"; return 1; fi
  if [ "$(wc -l <"$TMP/refused.err")" -ne 1 ]; then echo "FAIL: expected one line on stderr"; return 1; fi
  if ! grep -qF -- "$want" "$TMP/refused.err"; then echo "FAIL: stderr lacks: $want"; return 1; fi
  if grep -qiE "bad_alloc|out of memory|cannot allocate" "$TMP/refused.err"; then
    echo "FAIL: it tried to allocate"
    return 1
  fi
  if ls "$TMP"/out* >/dev/null 2>&1; then echo "FAIL: output left: $(ls "$TMP"/out*)"; return 1; fi
}
limited() {
  if [ "${BIPO_ASAN:-OFF}" = ON ]; then
    ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}max_allocation_size_mb=$((VLIMIT / 1024))" "$@"
  else
    (ulimit -v "$VLIMIT" && "$@")
  fi
}
loads() { limited "$@"; }
