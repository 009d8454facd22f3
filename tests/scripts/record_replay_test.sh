#!/usr/bin/env bash
# record_replay_test.sh CLEANARENA: a short physics tournament recorded with its frames
# (`tournament --record --record-frames`) replays bit-equal with `cleanarena replay`, episode
# by episode, and h5py (where installed) reads the dataset's frames.
set -euo pipefail
bin=$1
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$bin" tournament --scenarios paper-env-1 --agents transition-learner,oracle --seeds 1 --max-actions 2 \
  --out "$dir/out" --record "$dir/rec" --record-frames >"$dir/log" 2>&1 || { cat "$dir/log"; exit 1; }
grep -q "record: $dir/rec/dataset.hdf5 (2 episodes" "$dir/log" || { cat "$dir/log"; echo "no dataset line"; exit 1; }
out=$("$bin" replay "$dir/rec/dataset.hdf5")
echo "$out"
[ "$(grep -c 'bit-equal, 2 steps, states compared' <<<"$out")" = 2 ] || { echo "record_replay_test: not bit-equal"; exit 1; }
if /usr/bin/python3 -c 'import h5py' 2>/dev/null; then
  /usr/bin/python3 - "$dir/rec/dataset.hdf5" <<'PY'
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    for name in ("demo_0", "demo_1"):
        rgb = f["data"][name]["obs/rgb"]
        assert rgb.shape == (2, 480, 640, 3) and rgb.dtype == "uint8", rgb
        assert rgb[()].std() > 1.0, "a blank frame"
print("record_replay_test: frames read by h5py")
PY
fi
echo "record_replay_test: passed"
