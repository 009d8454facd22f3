#!/usr/bin/env bash
# GPU check (under 5 minutes) for a machine with an NVIDIA GPU and its EGL driver: builds if
# needed, checks that the renderer picks the NVIDIA EGL device rather than Mesa's llvmpipe, and
# measures 640x480 and 128x128 frames there against the bare clear + read-back floor.
# Exits non-zero when the frames are not rendered on the NVIDIA device.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${CLEANARENA_BUILD_DIR:-$root/build}
[ -x "$build/bench/bench_render" ] || "$root/scripts/dev" build
command -v nvidia-smi >/dev/null && nvidia-smi -L || echo "gpu_check: nvidia-smi not found"
out=$(mktemp -d)
timeout 240 "$build/bench/bench_render" --benchmark_filter='render_(640x480|128x128)' \
  --benchmark_min_time=0.5 --benchmark_out="$out/render.json" --benchmark_out_format=json \
  2> "$out/stderr"
renderer=$(grep -m1 '^renderer:' "$out/stderr" || true)
echo "gpu_check: $renderer"
/usr/bin/python3 "$root/scripts/bench_summary.py" "$out/summary.json" "$out/render.json"
if echo "$renderer" | grep -qi nvidia; then
  echo "gpu_check: OK, frames rendered on the NVIDIA EGL device"
else
  echo "gpu_check: FAILED, frames not rendered on an NVIDIA device" >&2
  exit 1
fi
