#!/usr/bin/env bash
# expect.sh STATUS REGEX COMMAND...: runs COMMAND and passes only when it exits with STATUS
# (a number, or "nonzero") AND its output (stdout and stderr together) matches the extended
# REGEX. ctest's PASS_REGULAR_EXPRESSION alone ignores the exit status; this checks both.
set -uo pipefail
want=$1
regex=$2
shift 2
out=$("$@" 2>&1)
rc=$?
printf '%s\n' "$out"
if [ "$want" = nonzero ]; then
  [ "$rc" -ne 0 ] || { echo "expect: exit status 0, wanted non-zero" >&2; exit 1; }
elif [ "$rc" -ne "$want" ]; then
  echo "expect: exit status $rc, wanted $want" >&2
  exit 1
fi
if ! grep -Eq -- "$regex" <<<"$out"; then
  echo "expect: output does not match: $regex" >&2
  exit 1
fi
echo "expect: exit $rc and output as expected"
