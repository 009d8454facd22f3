#!/usr/bin/env python3
"""Pairs each benchmark "<name>/ours" with its floor "<name>/floor" from the same run and
writes a list of {"name", "ours", "floor", "unit", "ratio"} (ratio = ours / floor; lower is
better) to the output file, atomically. Usage: bench_summary.py OUT.json RESULT.json...

A result file is either Google Benchmark's JSON output or a JSON list of entries that an
end-to-end run has already paired (written as-is into the summary)."""
import json
import os
import sys
import tempfile


def entries_from(path):
    with open(path) as f:
        data = json.load(f)
    if isinstance(data, list):  # already paired by an end-to-end run
        return data
    runs = {}
    for b in data.get("benchmarks", []):
        if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
            continue
        # "<base>/ours" or "<base>/floor", with Google Benchmark's suffixes
        # (/iterations:N, /manual_time, ...) dropped
        parts = b.get("run_name", b["name"]).split("/")
        role = next((p for p in parts if p in ("ours", "floor")), None)
        if role is None:
            continue
        name = "/".join(parts[: parts.index(role)]) + "/" + role
        runs[name] = b
    out = []
    for name, ours in runs.items():
        if not name.endswith("/ours"):
            continue
        base = name[: -len("/ours")]
        floor = runs.get(base + "/floor")
        if floor is None:
            print(f"bench_summary: {name} has no {base}/floor; skipped", file=sys.stderr)
            continue
        if ours["time_unit"] != floor["time_unit"]:
            raise SystemExit(f"bench_summary: {base}: units differ")
        entry = {
            "name": base,
            "ours": ours["real_time"],
            "floor": floor["real_time"],
            "unit": ours["time_unit"],
            "ratio": ours["real_time"] / floor["real_time"],
        }
        if "items_per_second" in ours:
            entry["ours_items_per_second"] = ours["items_per_second"]
        out.append(entry)
    return out


def main():
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    summary = []
    for path in sys.argv[2:]:
        summary.extend(entries_from(path))
    target = sys.argv[1]
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(target)), prefix=".summary.")
    with os.fdopen(fd, "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")
    os.replace(tmp, target)
    width = max([len(e["name"]) for e in summary] + [4])
    print(f"{'name':<{width}} {'ours':>12} {'floor':>12}  ratio")
    for e in summary:
        print(f"{e['name']:<{width}} {e['ours']:>10.3g}{e['unit']:>2} {e['floor']:>10.3g}{e['unit']:>2}"
              f"  {e['ratio']:.2f}")
    print(f"written: {target}")


if __name__ == "__main__":
    main()
