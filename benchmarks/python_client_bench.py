#!/usr/bin/env python3
"""Python client steps/s against a `cleanarena serve` it starts (GridEnv, loopback).

Each measurement is paired with a floor from the same run: the raw generated stub making the
same unary Step call and discarding the reply undecoded, so the ratio is what the client adds
(arrays, dicts, Gymnasium types) to the wire and the server; python_vector_64_stream steps
over a StepStream (make(..., stream=True)) against the same unary floor; python_vector_64_uint8
with class_probs in uint8 (make(..., probs_encoding="uint8")), its floor the same session's raw
call. The sessions run paper-env-1 with grid_fidelity.reobserve = ACTED_CELL (the fast model, as
bench_grpc measures it: the shipped EVERY_CELL re-reads all 135 cells a step, ~9 µs of server
work that is not the client's).

    PYTHONPATH=build/python:python python3 benchmarks/python_client_bench.py [OUT.json]

Writes a list of paired entries for scripts/bench_summary.py (µs per step call)."""
import json
import os
import sys
import tempfile
import time

import numpy as np

from google.protobuf import text_format

import cleanarena
from cleanarena.v1 import env_service_pb2 as pb
from cleanarena.v1 import scenario_pb2


def scenario():
    """paper-env-1 as the server ships it, re-reading only the acted cell."""
    s = scenario_pb2.Scenario()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "scenarios", "paper-env-1.textproto")) as f:
        text_format.Parse(f.read(), s)
    s.grid_fidelity.reobserve = scenario_pb2.GridFidelity.ACTED_CELL
    return s


def per_call_us(fn, seconds):
    calls, t0 = 0, time.perf_counter()
    while True:
        for _ in range(20):
            fn()
        calls += 20
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return 1e6 * elapsed / calls


def paired(ours, floor, rounds=7, seconds=0.25):
    """Medians over rounds that alternate the two, so that load on the machine hits both."""
    ours(), floor()  # warm
    a, b = [], []
    for _ in range(rounds):
        a.append(per_call_us(ours, seconds))
        b.append(per_call_us(floor, seconds))
    return {"ours": float(np.median(a)), "floor": float(np.median(b))}


def measure(address, num_envs, stream=False, encoding="float32"):
    env = cleanarena.make(scenario(), address=address, fidelity="grid", num_envs=num_envs,
                          autoreset="next_step", stream=stream, probs_encoding=encoding)
    env.reset(seed=0)
    session = env._session
    n = session.spec.num_actions - 1
    rng = np.random.default_rng(0)
    actions = [rng.integers(0, n, size=num_envs) for _ in range(64)]  # no STOP: long episodes
    i = [0]

    def ours():
        a = actions[i[0] % 64]
        i[0] += 1
        env.step(a if num_envs > 1 else int(a[0]))

    def floor():
        a = actions[i[0] % 64]
        i[0] += 1
        session.stub.Step(pb.StepRequest(session_id=session.id, actions=a.tolist()), timeout=10)

    result = paired(ours, floor)
    env.close()
    return result


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else None
    server = cleanarena.LocalServer()
    address = server.address
    entries = []
    try:
        for num_envs, stream, encoding in ((1, False, "float32"), (64, False, "float32"), (64, True, "float32"),
                                           (64, False, "uint8")):
            r = measure(address, num_envs, stream, encoding)
            name = (("python_single" if num_envs == 1 else f"python_vector_{num_envs}") + ("_stream" if stream else "")
                    + ("" if encoding == "float32" else "_" + encoding))
            steps = num_envs * 1e6 / r["ours"]
            entries.append({"name": name, "ours": r["ours"], "floor": r["floor"], "unit": "us",
                            "ratio": r["ours"] / r["floor"], "ours_items_per_second": steps})
            print(f"{name:18s} {r['ours']:8.1f} us per step call ({steps:9.0f} env steps/s), "
                  f"raw stub {r['floor']:8.1f} us: ratio {r['ours'] / r['floor']:.2f}")
    finally:
        server.stop()
    if out:
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(out)))
        with os.fdopen(fd, "w") as f:
            json.dump(entries, f, indent=2)
        os.replace(tmp, out)


if __name__ == "__main__":
    main()
