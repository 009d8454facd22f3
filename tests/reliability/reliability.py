"""The reliability suite (scripts/dev reliability): figures for a server no client can bring down.

Loopback only, bounded in count and time. Each phase prints its figures and they all go to
OUT/summary.json (written atomically):

  load     32 clients each step a GridEnv session for STEPS steps at once: failed steps, p50/p99
           latency, the server's resident memory growth between two equal rounds; then clients
           over --max-sessions get RESOURCE_EXHAUSTED at once while the admitted ones step on.
  reap     CYCLES times: a client process opens a session, steps it and is SIGKILLed; the
           sessions are reaped after the idle timeout, and the server's threads and file
           descriptors come back to their level (nothing leaked).
  signals  serve SIGTERM/SIGINT at random moments of start-up and serving (tries), exit 0 in 6 s.
  resume   a GridEnv tournament SIGKILLed at random moments (kills) and resumed: every episode
           once, equal to an uninterrupted run's.
  hostile  every scenario field at hostile values, GRID and PHYSICS (server_test's sweep).
  faults   serve --allow-test-faults: for each injected fault (crash, hang, nan, alloc, grow) in one
           physics session's worker, that session's calls fail with ABORTED while another physics
           session and a GridEnv session step on, the server answers, and no worker is left
           behind once the sessions are closed.

usage: reliability.py BIN BUILD_DIR OUT [--quick]
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import grpc

from cleanarena.v1 import env_service_pb2 as pb
from cleanarena.v1 import env_service_pb2_grpc as pb_grpc


def start_server(bin_path, *args):
    proc = subprocess.Popen([bin_path, "serve", "--address", "127.0.0.1:0", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    line = proc.stdout.readline()  # "cleanarena serve: listening on 127.0.0.1:0 (port N)..."
    port = int(line.split("(port ")[1].split(")")[0])
    return proc, f"127.0.0.1:{port}"


def proc_status(pid, key):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return -1


def fds(pid):
    return len(os.listdir(f"/proc/{pid}/fd"))


def stop(proc):
    proc.send_signal(signal.SIGTERM)
    return proc.wait(timeout=10)


def client_steps(address, steps, latencies, failures, barrier):
    channel = grpc.insecure_channel(address)
    stub = pb_grpc.EnvServiceStub(channel)
    try:
        s = stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.GRID, autoreset=pb.NEXT_STEP), timeout=10)
        stub.Reset(pb.ResetRequest(session_id=s.session_id), timeout=10)
    except grpc.RpcError as e:
        failures.append(f"create: {e.code()}")
        barrier.wait()
        return
    barrier.wait()
    n = s.spec.rows * s.spec.cols
    for i in range(steps):
        t0 = time.perf_counter()
        try:
            stub.Step(pb.StepRequest(session_id=s.session_id, actions=[(i * 37 + 11) % n]), timeout=10)
        except grpc.RpcError as e:
            failures.append(f"step: {e.code()}")
            continue
        latencies.append(time.perf_counter() - t0)
    stub.CloseSession(pb.SessionRequest(session_id=s.session_id), timeout=10)
    channel.close()


def load(bin_path, clients, steps):
    proc, address = start_server(bin_path, "--max-sessions", str(clients))
    rounds = []
    try:
        for _ in range(3):  # a warm-up round, then two measured rounds
            latencies, failures = [], []
            barrier = threading.Barrier(clients)
            threads = [threading.Thread(target=client_steps, args=(address, steps, latencies, failures, barrier))
                       for _ in range(clients)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            latencies.sort()
            rounds.append({"steps": len(latencies), "failed": len(failures), "rss_kib": proc_status(proc.pid, "VmRSS"),
                           "p50_ms": 1e3 * latencies[len(latencies) // 2] if latencies else None,
                           "p99_ms": 1e3 * latencies[int(len(latencies) * 0.99)] if latencies else None})
        # over the cap: all sessions held, one more is refused at once
        channel = grpc.insecure_channel(address)
        stub = pb_grpc.EnvServiceStub(channel)
        held = [stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.GRID), timeout=10).session_id for _ in range(clients)]
        t0 = time.perf_counter()
        try:
            stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.GRID), timeout=10)
            over = "OK"
        except grpc.RpcError as e:
            over = str(e.code().name)
        refused_ms = 1e3 * (time.perf_counter() - t0)
        still = 0
        for sid in held:
            stub.Reset(pb.ResetRequest(session_id=sid), timeout=10)
            stub.Step(pb.StepRequest(session_id=sid, actions=[0]), timeout=10)
            still += 1
        channel.close()
    finally:
        exit_code = stop(proc)
    growth = (rounds[2]["rss_kib"] - rounds[1]["rss_kib"]) / rounds[1]["rss_kib"]
    return {"clients": clients, "steps_per_client": steps, "rounds": rounds[1:],
            "failed_steps": rounds[1]["failed"] + rounds[2]["failed"], "rss_growth": growth,
            "over_cap_status": over, "over_cap_ms": refused_ms, "admitted_still_stepping": still,
            "server_exit": exit_code}


CHILD = """
import sys, time, grpc
from cleanarena.v1 import env_service_pb2 as pb, env_service_pb2_grpc as pb_grpc
stub = pb_grpc.EnvServiceStub(grpc.insecure_channel(sys.argv[1]))
s = stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.GRID), timeout=10)
stub.Reset(pb.ResetRequest(session_id=s.session_id), timeout=10)
print("ready", flush=True)
while True:
    stub.Step(pb.StepRequest(session_id=s.session_id, actions=[0]), timeout=10)
    stub.Reset(pb.ResetRequest(session_id=s.session_id), timeout=10)
"""


def reap(bin_path, cycles, env):
    cap = cycles + 8
    proc, address = start_server(bin_path, "--idle-timeout-s", "1", "--max-sessions", str(cap))
    channel = grpc.insecure_channel(address)
    stub = pb_grpc.EnvServiceStub(channel)

    def kill_clients(n):
        for _ in range(n):
            child = subprocess.Popen([sys.executable, "-c", CHILD, address], stdout=subprocess.PIPE, text=True, env=env)
            child.stdout.readline()
            time.sleep(0.02)
            child.kill()
            child.wait()

    def all_reaped():
        # the cap admits `cap` sessions again only when none of the killed clients' is left
        # (idle timeout 1 s, reaper period 2 s)
        deadline = time.time() + 10
        while time.time() < deadline:
            ids = []
            try:
                for _ in range(cap):
                    ids.append(stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.GRID), timeout=10).session_id)
                ok = True
            except grpc.RpcError:
                ok = False
            for sid in ids:
                stub.CloseSession(pb.SessionRequest(session_id=sid), timeout=10)
            if ok:
                return True
            time.sleep(0.5)
        return False

    try:
        kill_clients(3)  # warm-up: gRPC's thread pool grows to its working size
        warm = all_reaped()
        time.sleep(1.0)
        threads0, fds0 = proc_status(proc.pid, "Threads"), fds(proc.pid)
        kill_clients(cycles)
        reaped = warm and all_reaped()
        time.sleep(1.0)
        threads1, fds1 = proc_status(proc.pid, "Threads"), fds(proc.pid)
    finally:
        channel.close()
        exit_code = stop(proc)
    return {"cycles": cycles, "all_reaped": reaped, "threads": [threads0, threads1], "fds": [fds0, fds1],
            "server_exit": exit_code}


def resume(bin_path, kills, out):
    """A GridEnv tournament SIGKILLed at random moments `kills` times, resumed each time, ends
    with every episode exactly once and equal to an uninterrupted run's (same seeds)."""
    import random
    rng = random.Random(7)
    args = ["tournament", "--fidelity", "grid", "--scenarios", "paper-env-1,paper-env-2", "--agents",
            "transition-learner,boustrophedon,random,lookahead,oracle", "--seeds", "3", "--max-actions", "80",
            "--threads", "2"]
    ref, cut = os.path.join(out, "resume-reference"), os.path.join(out, "resume-killed")
    for d in (ref, cut):
        subprocess.run(["rm", "-rf", d], check=True)
    t0 = time.time()
    subprocess.run([bin_path, *args, "--out", ref], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    full_s = time.time() - t0
    killed = 0
    while killed < kills:
        p = subprocess.Popen([bin_path, *args, "--out", cut], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.0, 0.8 * full_s))
        if p.poll() is None:
            p.kill()
            killed += 1
        p.wait()
        if p.returncode == 0 and killed >= kills:
            break
        if p.returncode == 0:  # finished before the kill: start over to kill it again
            subprocess.run(["rm", "-rf", cut], check=True)
    subprocess.run([bin_path, *args, "--out", cut], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)

    def episodes(d):
        with open(os.path.join(d, "episodes.jsonl")) as f:
            lines = [json.loads(l) for l in f if l.strip()]
        return lines, {(e["scenario"], e["agent"], e["seed"]): e for e in lines}

    ref_lines, ref_map = episodes(ref)
    cut_lines, cut_map = episodes(cut)
    same = all(json.dumps(cut_map.get(k), sort_keys=True) == json.dumps(v, sort_keys=True) for k, v in ref_map.items())
    return {"kills": killed, "episodes": len(ref_lines), "lines_after": len(cut_lines), "distinct_after": len(cut_map),
            "equal_to_uninterrupted": same, "uninterrupted_s": full_s}


def children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


def faults(bin_path, rounds):
    proc, address = start_server(bin_path, "--allow-test-faults", "--physics-call-timeout-s", "5")
    channel = grpc.insecure_channel(address)
    stub = pb_grpc.EnvServiceStub(channel)
    figures = {"rounds": rounds, "faults": {}, "others_failed_steps": 0}
    try:
        for kind in ["crash", "hang", "nan", "alloc", "grow"]:
            ok = 0
            for _ in range(rounds):
                faulty = stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.PHYSICS, test_fault=kind + "@2"), timeout=120)
                healthy = stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.PHYSICS), timeout=120)
                grid = stub.CreateSession(pb.CreateSessionRequest(fidelity=pb.GRID), timeout=30)
                for s in (faulty, healthy, grid):
                    stub.Reset(pb.ResetRequest(session_id=s.session_id, seeds=[3]), timeout=120)
                stub.Step(pb.StepRequest(session_id=faulty.session_id, actions=[40]), timeout=120)
                code = None
                try:  # the hang: the worker's call timeout (5 s here), then ABORTED
                    stub.Step(pb.StepRequest(session_id=faulty.session_id, actions=[41]), timeout=120)
                except grpc.RpcError as e:
                    code = e.code()
                for a in (40, 41, 42):
                    for s in (healthy, grid):
                        try:
                            stub.Step(pb.StepRequest(session_id=s.session_id, actions=[a]), timeout=120)
                        except grpc.RpcError:
                            figures["others_failed_steps"] += 1
                stub.ListScenarios(pb.ListScenariosRequest(), timeout=10)  # the server answers
                for s in (faulty, healthy, grid):
                    stub.CloseSession(pb.SessionRequest(session_id=s.session_id), timeout=30)
                ok += code == grpc.StatusCode.ABORTED
            figures["faults"][kind] = f"{ok}/{rounds} ABORTED"
            figures.setdefault("aborted", 0)
            figures["aborted"] += ok
        time.sleep(0.5)
        figures["workers_left"] = len(children(proc.pid))
    finally:
        channel.close()
        figures["server_exit"] = stop(proc)
    figures["ok"] = (figures.get("aborted") == len(figures["faults"]) * rounds and figures["others_failed_steps"] == 0 and
                     figures["workers_left"] == 0 and figures["server_exit"] == 0)
    return figures


def main():
    bin_path, build_dir, out = sys.argv[1], sys.argv[2], sys.argv[3]
    quick = "--quick" in sys.argv
    os.makedirs(out, exist_ok=True)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ)
    summary = {}
    summary["load"] = load(bin_path, 32, 50 if quick else 500)
    print("load:", json.dumps(summary["load"]), flush=True)
    summary["reap"] = reap(bin_path, 20 if quick else 1000, env)
    print("reap:", json.dumps(summary["reap"]), flush=True)
    tries = 20 if quick else 100
    r = subprocess.run(["bash", os.path.join(root, "tests/scripts/serve_signals_test.sh"), bin_path, str(tries)],
                       capture_output=True, text=True)
    summary["signals"] = {"tries": tries, "ok": r.returncode == 0, "output": r.stdout.strip().splitlines()[-3:]}
    print("signals:", json.dumps(summary["signals"]), flush=True)
    summary["resume"] = resume(bin_path, 20 if quick else 100, out)
    print("resume:", json.dumps(summary["resume"]), flush=True)
    hostile_env = dict(env, CLEANARENA_HOSTILE_PHYSICS="1")
    r = subprocess.run([os.path.join(build_dir, "tests/server_test"), "--gtest_filter=*HostileValues*"], capture_output=True,
                       text=True, env=hostile_env)
    lines = [l for l in r.stdout.splitlines() if l.startswith("hostile")]
    summary["hostile"] = {"ok": r.returncode == 0, "figures": lines}
    print("hostile:", json.dumps(summary["hostile"]), flush=True)
    summary["faults"] = faults(bin_path, 1 if quick else 3)
    print("faults:", json.dumps(summary["faults"]), flush=True)
    ok = (summary["faults"]["ok"] and summary["load"]["failed_steps"] == 0 and summary["load"]["over_cap_status"] == "RESOURCE_EXHAUSTED" and
          summary["load"]["admitted_still_stepping"] == 32 and summary["load"]["rss_growth"] <= 0.05 and
          summary["reap"]["all_reaped"] and summary["reap"]["threads"][1] <= summary["reap"]["threads"][0] and
          summary["reap"]["fds"][1] <= summary["reap"]["fds"][0] and summary["signals"]["ok"] and summary["hostile"]["ok"] and
          summary["resume"]["lines_after"] == summary["resume"]["episodes"] == summary["resume"]["distinct_after"] and
          summary["resume"]["equal_to_uninterrupted"])
    summary["ok"] = ok
    fd, tmp = tempfile.mkstemp(dir=out)
    with os.fdopen(fd, "w") as f:
        json.dump(summary, f, indent=2)
    os.replace(tmp, os.path.join(out, "summary.json"))
    print("reliability:", "all figures within their goals" if ok else "FAILED (see summary.json)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
