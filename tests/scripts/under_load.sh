#!/usr/bin/env bash
# under_load.sh RUNS COMMAND...: runs COMMAND RUNS times while two busy loops load both cores
# (a loaded 2-core CI machine), and reports how many runs failed. For timing-sensitive tests:
#   tests/scripts/under_load.sh 50 build/tests/server_test --gtest_filter='*Deadline*:*Reaping*'
set -uo pipefail
runs=$1
shift
busy=()
for _ in 1 2; do
  (while :; do :; done) &
  busy+=($!)
done
trap 'kill "${busy[@]}" 2>/dev/null' EXIT
failed=0
for ((i = 1; i <= runs; i++)); do
  if ! "$@" >/tmp/under_load.$$.log 2>&1; then
    failed=$((failed + 1))
    echo "run $i failed:" >&2
    grep -E "Failure|FAILED|Expected|Which is|error" /tmp/under_load.$$.log | head -n 12 >&2
  fi
done
rm -f /tmp/under_load.$$.log
echo "under_load: $((runs - failed)) passed, $failed failed"
[ "$failed" -eq 0 ]
