#!/usr/bin/env bash
# Runs a command as N ranks on this machine, the way torchrun would, without torchrun: sets RANK,
# WORLD_SIZE, LOCAL_RANK, MASTER_ADDR=127.0.0.1 and MASTER_PORT for each copy, prefixes each
# rank's stderr with [rank R], and stops the others as soon as one fails.
#
#   scripts/dist_local.sh N [--port P] [--threads T] -- COMMAND [ARGS...]
#
# --port: the rendezvous port (default: a free one from the 20000-39999 range); --threads: the
# OMP/BLAS threads of each rank (default 1, as torchrun). The exit status is 0 when every rank
# exits 0, else the first failing rank's status.
set -uo pipefail
usage() { echo "usage: $0 N [--port P] [--threads T] -- COMMAND [ARGS...]" >&2; exit 2; }
[ $# -ge 1 ] || usage
n=$1; shift
case "$n" in ''|*[!0-9]*) usage ;; esac
[ "$n" -ge 1 ] || usage
port="" threads=1
while [ $# -gt 0 ] && [ "$1" != "--" ]; do
  case "$1" in
    --port) port=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    *) usage ;;
  esac
done
[ "${1:-}" = "--" ] || usage
shift
[ $# -ge 1 ] || usage
if [ -z "$port" ]; then
  # A port nobody listens on (ss is in iproute2; without it, trust the random pick).
  for _ in $(seq 50); do
    port=$((20000 + RANDOM % 20000))
    if ! command -v ss >/dev/null 2>&1 || ! ss -ltn 2>/dev/null | grep -q ":$port "; then break; fi
  done
fi
pids=()
for ((r = 0; r < n; r++)); do
  RANK=$r WORLD_SIZE=$n LOCAL_RANK=$r MASTER_ADDR=127.0.0.1 MASTER_PORT=$port \
    OMP_NUM_THREADS=$threads OPENBLAS_NUM_THREADS=$threads \
    "$@" 2> >(sed -u "s/^/[rank $r] /" >&2) &
  pids+=($!)
done
status=0
# Wait for each rank as it ends; the first failure stops the rest.
live=("${pids[@]}")
while [ ${#live[@]} -gt 0 ]; do
  done_pid=""
  wait -n -p done_pid "${live[@]}"
  rc=$?
  [ -n "$done_pid" ] || break
  rest=()
  for p in "${live[@]}"; do [ "$p" != "$done_pid" ] && rest+=("$p"); done
  live=("${rest[@]}")
  if [ "$rc" -ne 0 ] && [ "$status" -eq 0 ]; then
    status=$rc
    for p in "${live[@]}"; do kill "$p" 2>/dev/null; done
  fi
done
wait 2>/dev/null
exit "$status"
