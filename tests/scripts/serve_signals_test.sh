#!/usr/bin/env bash
# `cleanarena serve` shuts down cleanly (exit 0) on SIGTERM or SIGINT at any moment of its
# start-up and after: the signals are blocked from before the first library initializer (ELF
# .preinit_array) until main's sigwait. Each try waits until the process shows them blocked
# (/proc/PID/status SigBlk, or more than one thread: the dynamic loader is done, ~25 ms on a
# 2-core VM; before that no code of ours runs and the default action applies; a thread in
# sigwait shows them unblocked), then signals it after a random delay in [0, 600) ms: during
# static initialisation, argument parsing, server start or serving.
set -euo pipefail
bin=${1:?usage: serve_signals_test.sh path/to/cleanarena [tries]}
tries=${2:-24}
bin_path=$(readlink -f "$bin")
failed=0
for ((i = 0; i < tries; ++i)); do
  sig=TERM
  ((i % 4 == 3)) && sig=INT
  delay_ms=$((RANDOM % 600))
  "$bin" serve --address 127.0.0.1:0 >/dev/null 2>&1 &
  pid=$!
  past_loader=0
  for ((w = 0; w < 5000; ++w)); do  # SIGINT and SIGTERM are bits 2 and 15 of SigBlk (0x4002)
    # the process must be ours: the forked shell before its exec shows its own mask (bash blocks
    # SIGTERM around a fork) while it has SIGINT ignored (a background job's), and a SIGINT sent
    # then is discarded — the try hung, not the server
    [[ "$(readlink "/proc/$pid/exe" 2>/dev/null)" == "$bin_path" ]] || continue
    read -r blk threads < <(awk '/^SigBlk:/ {b = $2} /^Threads:/ {t = $2} END {print b, t}' "/proc/$pid/status" 2>/dev/null) || true
    if [[ -n "${blk:-}" ]] && { (((16#$blk & 0x4002) == 0x4002)) || ((threads > 1)); }; then
      past_loader=1
      break
    fi
  done
  if ((past_loader == 0)); then
    echo "serve_signals_test: the process never showed SIGTERM blocked"
    failed=$((failed + 1))
  fi
  sleep "$(printf '0.%03d' "$delay_ms")"
  kill -s "$sig" "$pid" 2>/dev/null || true
  start=$(date +%s%N)
  status=0
  wait "$pid" || status=$?
  took_ms=$(( ($(date +%s%N) - start) / 1000000 ))
  if ((status != 0 || took_ms > 6000)); then
    echo "serve_signals_test: SIG$sig after ${delay_ms} ms: exit $status after ${took_ms} ms (want 0 within 6 s)"
    failed=$((failed + 1))
  fi
done
echo "serve_signals_test: $tries tries, $failed failed"
((failed == 0))
