"""RobotDriver conformance (docs/robot-driver.md): the same checks against the simulated driver
(`cleanarena serve-robot-sim`) and the Python template bridge
(python/examples/robot_driver_template.py), each started as its own process."""
import math
import os
import re
import subprocess
import sys
import threading
import time

import grpc
import numpy as np
import pytest

from cleanarena.v1 import robot_driver_pb2 as pb
from cleanarena.v1 import robot_driver_pb2_grpc as pb_grpc

BINARY = os.environ.get("CLEANARENA_BIN", "build/bin/cleanarena")
TEMPLATE = os.path.join(os.path.dirname(__file__), "..", "examples", "robot_driver_template.py")


def _start(cmd):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    line = proc.stdout.readline()
    m = re.search(r"on port (\d+)", line)
    assert m, f"driver did not start: {line}"
    return proc, f"127.0.0.1:{m.group(1)}"


@pytest.fixture(params=["sim", "template"])
def driver(request):
    if request.param == "sim":
        proc, target = _start([BINARY, "serve-robot-sim", "--address", "127.0.0.1:0", "--lease-ms", "200"])
    else:
        proc, target = _start([sys.executable, TEMPLATE, "--address", "127.0.0.1:0", "--lease-ms", "200"])
    channel = grpc.insecure_channel(target, options=[("grpc.max_receive_message_length", 64 << 20)])
    stub = pb_grpc.RobotDriverStub(channel)
    yield stub
    channel.close()
    proc.terminate()
    proc.wait(10)


def _path(stub, info, waypoints, path_id=1, epoch=None):
    req = pb.ExecutePathRequest(path_id=path_id, epoch=stub.GetState(pb.GetStateRequest()).epoch if epoch is None else epoch)
    for p, speed, vacuum in waypoints:
        w = req.waypoints.add()
        w.p_B.x, w.p_B.y, w.p_B.z = p
        w.axis_B.z = -1.0
        w.speed_mps, w.vacuum_on = speed, vacuum
    return req


def _run(stub, req, heartbeat=True, on_progress=None):
    """Runs a path, heartbeating; returns (final progress, longest gap between messages, s).
    on_progress: called once, at the first progress message that is not the last."""
    stop = threading.Event()

    def beat():
        while heartbeat and not stop.wait(0.05):
            stub.Heartbeat(pb.HeartbeatRequest(), timeout=0.5)
    t = threading.Thread(target=beat)
    t.start()
    last, gap, final = time.monotonic(), 0.0, None
    try:
        for p in stub.ExecutePath(req, timeout=60):
            now = time.monotonic()
            gap, last = max(gap, now - last), now
            if p.done:
                final = p
            elif on_progress is not None:
                on_progress()
                on_progress = None
    finally:
        stop.set()
        t.join()
    assert final is not None, "the stream ends with a done message"
    return final, gap


def _above_tool(stub, dz):
    s = stub.GetState(pb.GetStateRequest())
    return (s.X_BTool.p.x, s.X_BTool.p.y, s.X_BTool.p.z + dz)


def test_info_is_usable(driver):
    info = driver.GetInfo(pb.GetInfoRequest())
    lo, hi = info.workspace_min_B, info.workspace_max_B
    assert lo.x < hi.x and lo.y < hi.y and lo.z < hi.z
    assert info.max_tool_speed_mps > 0 and 10 <= info.lease_ms <= 10000
    assert info.camera.width > 0 and info.camera.fx > 0 and info.camera.fy > 0
    q = info.X_BC
    assert math.isclose(q.qw ** 2 + q.qx ** 2 + q.qy ** 2 + q.qz ** 2, 1.0, abs_tol=1e-6)
    assert info.driver_version and info.base_frame


def test_a_frame_is_what_it_says(driver):
    f = driver.Capture(pb.CaptureRequest(), timeout=10)
    assert (f.intrinsics.width, f.intrinsics.height) == (f.width, f.height)
    assert len(f.rgb) == f.width * f.height * 3
    depth = np.frombuffer(f.depth, dtype="<f4")
    assert depth.size == f.width * f.height and np.all(np.isfinite(depth)) and np.all(depth >= 0)


def test_a_path_runs_reports_progress_and_ends_ok(driver):
    info = driver.GetInfo(pb.GetInfoRequest())
    final, gap = _run(driver, _path(driver, info, [(_above_tool(driver, -0.02), 0.2, False), (_above_tool(driver, 0.0), 0.2, False)]))
    assert final.code == pb.PATH_OK, final.message
    assert final.waypoints_done == 2
    assert gap < 0.2, "a running path says something at least every 200 ms"


def test_bad_paths_are_refused_before_moving(driver):
    info = driver.GetInfo(pb.GetInfoRequest())
    final, _ = _run(driver, _path(driver, info, [((float("nan"), 0.0, 1.0), 0.1, False)]))
    assert final.code == pb.PATH_INVALID and final.waypoints_done == 0
    final, _ = _run(driver, _path(driver, info, [(_above_tool(driver, -0.01), 0.1, False)], epoch=10 ** 9))
    assert final.code == pb.PATH_STALE_EPOCH, "a path planned in another epoch is never run"


def test_stop_latches_is_idempotent_and_only_clear_fault_clears_it(driver):
    info = driver.GetInfo(pb.GetInfoRequest())
    driver.Stop(pb.StopRequest(reason="test"))
    s = driver.Stop(pb.StopRequest(reason="again"))
    assert s.estopped and not s.ready
    final, _ = _run(driver, _path(driver, info, [(_above_tool(driver, -0.01), 0.1, False)]))
    assert final.code == pb.PATH_STOPPED
    with pytest.raises(grpc.RpcError) as e:
        driver.Reset(pb.ResetRobotRequest(seed=1), timeout=30)
    assert e.value.code() == grpc.StatusCode.FAILED_PRECONDITION, "Reset never clears a latched stop"
    before = driver.GetState(pb.GetStateRequest()).epoch
    s = driver.ClearFault(pb.ClearFaultRequest())
    assert s.ready and not s.estopped and s.epoch > before
    driver.Reset(pb.ResetRobotRequest(seed=1), timeout=30)


def test_stop_works_while_a_path_runs(driver):
    info = driver.GetInfo(pb.GetInfoRequest())
    far = _above_tool(driver, -0.3)
    stopped = []

    def stop():  # from another thread, while the stream is open
        t = threading.Thread(target=lambda: stopped.append(driver.Stop(pb.StopRequest(reason="mid-path"), timeout=1)))
        t.start()
        stopped.append(time.monotonic())
    final, _ = _run(driver, _path(driver, info, [(far, 0.002, False)]), on_progress=stop)  # minutes at this speed
    assert stopped, "the path was running"
    assert final.code == pb.PATH_STOPPED, final.message
    assert time.monotonic() - stopped[0] < 1.0, "stopped at once"


def test_the_lease_halts_a_path_when_the_client_goes_quiet(driver):
    info = driver.GetInfo(pb.GetInfoRequest())
    req = _path(driver, info, [(_above_tool(driver, -0.3), 0.002, False)])  # minutes at this speed
    t0 = time.monotonic()
    final, _ = _run(driver, req, heartbeat=False)
    took = time.monotonic() - t0
    assert final.code == pb.PATH_FAULT and "watchdog" in final.message, final.message
    # the lease, plus scheduling on a loaded machine (the latch itself is timed in bench_driver)
    assert took < 0.2 + 0.8, f"halted {took:.3f} s after the path started, lease 0.2 s"
    s = driver.GetState(pb.GetStateRequest())
    assert s.fault and not s.vacuum_on and s.epoch > req.epoch, "latched, vacuum off, a new epoch"
    final, _ = _run(driver, req)
    assert final.code in (pb.PATH_STALE_EPOCH, pb.PATH_FAULT), "the old path is never resumed"


def test_a_policy_runs_on_the_robot_by_changing_only_the_fidelity():
    """`serve --robot-driver`: a session of fidelity "robot" drives serve-robot-sim's arm; the
    robot is leased to one session at a time; a server without a robot refuses the fidelity."""
    import cleanarena
    proc, target = _start([BINARY, "serve-robot-sim", "--address", "127.0.0.1:0"])
    try:
        with cleanarena.LocalServer("--robot-driver", target, "--robot-max-tool-speed", "0.5", binary=BINARY) as server:
            env = cleanarena.make("paper-env-1", address=server.address, fidelity="robot", seed=0)
            obs, info = env.reset(seed=0)
            assert info["privileged"]["available"], "serve-robot-sim offers its ground truth"
            with pytest.raises(grpc.RpcError) as e:
                cleanarena.make("paper-env-1", address=server.address, fidelity="robot")
            assert e.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED and "leased" in e.value.details()
            total = 0.0
            for cell in (60, 61, 70):
                obs, reward, terminated, truncated, info = env.step(cell)
                assert not truncated and info["fault"] == "", info["fault"]
                total += reward
            assert info["privileged"]["dirt_fraction"] < 1.0, "the arm cleaned"
            env.close()
            again = cleanarena.make("paper-env-1", address=server.address, fidelity="robot")  # the lease is back
            again.close()
        with cleanarena.LocalServer(binary=BINARY) as plain:
            with pytest.raises(grpc.RpcError) as e:
                cleanarena.make("paper-env-1", address=plain.address, fidelity="robot")
            assert e.value.code() == grpc.StatusCode.FAILED_PRECONDITION and "--robot-driver" in e.value.details()
    finally:
        proc.terminate()
        proc.wait(10)
