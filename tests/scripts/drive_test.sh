#!/usr/bin/env bash
# drive_test.sh CLEANARENA: `cleanarena drive` against `cleanarena serve-robot-sim`, as a user
# runs them: an executed episode; the driver process dying mid-path (a non-zero exit naming the
# failure); the drive process SIGKILLed mid-episode (its command log parses to its last complete
# record); an unreachable driver.
set -uo pipefail
bin=$1
work=$(mktemp -d)
pids=()
trap 'for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; wait "$p" 2>/dev/null; done; rm -rf "$work"' EXIT
failures=0
check() {  # check NAME CONDITION...
  local name=$1
  shift
  if "$@"; then echo "ok: $name"; else echo "FAIL: $name" >&2; failures=$((failures + 1)); fi
}

# starts a driver on a free port; sets $port
start_driver() {
  local log=$work/driver.$RANDOM.log
  "$bin" serve-robot-sim --address 127.0.0.1:0 "$@" >"$log" 2>&1 &
  pids+=($!)
  port=
  for _ in $(seq 100); do
    port=$(sed -n 's/.* on port \([0-9]*\).*/\1/p' "$log")
    [ -n "$port" ] && return 0
    sleep 0.05
  done
  echo "driver did not start: $(cat "$log")" >&2
  return 1
}

start_driver
out=$("$bin" drive --driver 127.0.0.1:$port --execute --max-tool-speed 0.5 --max-actions 12 --out "$work/ok" 2>&1)
rc=$?
echo "$out"
check "an executed episode ends well" [ "$rc" -eq 0 ]
check "it reports the dirt left" grep -Eq "dirt left [0-9.]+ %" <<<"$out"
check "it writes the record" [ -s "$work/ok/episodes.jsonl" ]

# recorded: one demo, in the layout; replay says it has no world to re-run a robot's episode in
out=$("$bin" drive --driver 127.0.0.1:$port --execute --max-tool-speed 0.5 --max-actions 3 --out "$work/rec_out" \
  --record "$work/rec" 2>&1)
check "a recorded episode ends well" [ "$?" -eq 0 ]
check "it names its dataset" grep -q "record: $work/rec/dataset.hdf5" <<<"$out"
out=$("$bin" replay "$work/rec/dataset.hdf5" 2>&1)
check "replay refuses a robot's episode, saying why" [ "$?" -eq 2 ]
check "... on a robot" grep -q "recorded on a robot" <<<"$out"

start_driver --inject die_in_path=1
out=$("$bin" drive --driver 127.0.0.1:$port --execute --max-tool-speed 0.5 --max-actions 12 --out "$work/died" 2>&1)
rc=$?
echo "$out"
check "a driver dying mid-path is a non-zero exit" [ "$rc" -eq 1 ]
check "naming the failure" grep -Eq "robot failure: fault: (driver: path [0-9]+ ended without a status|watchdog)" <<<"$out"

# a stopped driver process (SIGSTOP mid-episode): the adapter's watchdog ends the episode
start_driver --inject latency_ms=20
driver_pid=${pids[-1]}
"$bin" drive --driver 127.0.0.1:$port --execute --max-tool-speed 0.5 --max-actions 40 --out "$work/frozen" >"$work/frozen.out" 2>&1 &
drive_pid=$!
pids+=($drive_pid)
for _ in $(seq 200); do
  grep -q '"kind":"path"' "$work/frozen/commands.log" 2>/dev/null && break
  sleep 0.02
done
kill -STOP "$driver_pid"
wait $drive_pid
rc=$?
kill -CONT "$driver_pid"
cat "$work/frozen.out"
check "a frozen driver is a non-zero exit" [ "$rc" -eq 1 ]
check "by the watchdog, or the call's deadline" grep -Eq "robot failure: .*(watchdog|deadline|Deadline|ended without a status)|cannot start" "$work/frozen.out"

start_driver --inject latency_ms=40
"$bin" drive --driver 127.0.0.1:$port --execute --max-tool-speed 0.5 --max-actions 40 --out "$work/killed" >/dev/null 2>&1 &
drive_pid=$!
pids+=($drive_pid)
for _ in $(seq 200); do
  [ -f "$work/killed/commands.log" ] && [ "$(wc -l <"$work/killed/commands.log")" -ge 12 ] && break
  sleep 0.05
done
kill -9 $drive_pid
wait $drive_pid 2>/dev/null
check "the killed drive left a log" [ -s "$work/killed/commands.log" ]
verdict=$(/usr/bin/python3 - "$work/killed/commands.log" <<'PY'
import json, sys
def fnv(b):
    h = 0xcbf29ce484222325
    for c in b:
        h = ((h ^ c) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return "%016x" % h
data = open(sys.argv[1], "rb").read()
lines = data.split(b"\n")
tail = lines.pop()  # after the last newline: empty, or a record cut by the kill
good = 0
for line in lines:
    body, _, sum_ = line.rpartition(b"\t")
    if fnv(body) != sum_.decode() or json.loads(body)["seq"] != good:
        print("bad record", good); sys.exit(0)
    good += 1
print("records", good, "cut", len(tail))
PY
)
echo "$verdict"
check "every complete record verifies, in order" grep -Eq "^records [1-9][0-9]* cut [0-9]+$" <<<"$verdict"

out=$("$bin" drive --driver 127.0.0.1:1 --out "$work/none" 2>&1)
rc=$?
check "an unreachable driver is exit 2" [ "$rc" -eq 2 ]
check "naming GetInfo and the target" grep -q "robot driver 127.0.0.1:1: GetInfo failed" <<<"$out"

[ "$failures" -eq 0 ] && echo "drive_test: all passed" || { echo "drive_test: $failures failed" >&2; exit 1; }
