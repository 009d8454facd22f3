"""A RobotDriver bridge to start from: the protocol of docs/robot-driver.md over a small
kinematic stand-in arm and a synthetic depth camera.

A robot team replaces the three marked parts with their stack: `Arm` (move the tool along a
straight segment with the vacuum on or off, halt at once), `Camera.capture` (a registered RGB +
depth frame) and the numbers `GetInfo` reports (what the robot enforces, the calibration). The
rest — the lease watchdog, epochs, latched stops, progress streaming, validation — is the
contract and stays.

    PYTHONPATH=build/python python3 python/examples/robot_driver_template.py --address 127.0.0.1:50061

Then `cleanarena drive --driver 127.0.0.1:50061` talks to it. It implements no EvalTruth (a
real robot has no ground truth), so cleanarena reports "n/a" for the dirt left.
"""
import argparse
import math
import signal
import threading
import time
from concurrent import futures

import grpc
import numpy as np

from cleanarena.v1 import robot_driver_pb2 as pb
from cleanarena.v1 import robot_driver_pb2_grpc as pb_grpc

VERSION = "cleanarena-template-driver 1"
PROGRESS_S = 0.04  # a running path reports at least this often


# --- replace: the arm -------------------------------------------------------------------------
class Arm:
    """A kinematic stand-in: the tool moves at the commanded speed, `time_scale` times faster
    than real time; `halt` stops it within one control tick (10 ms)."""

    HOME = np.array([0.15, 0.55, 1.15])
    WORKSPACE = (np.array([-0.3, -0.9, 0.70]), np.array([1.3, 0.9, 1.6]))
    MAX_SPEED = 1.0

    def __init__(self, time_scale):
        self.p = self.HOME.copy()
        self.vacuum = False
        self.clock = 0.0
        self.time_scale = time_scale
        self._halt = threading.Event()

    def halt(self):
        self._halt.set()
        self.vacuum = False

    def move(self, target, speed, vacuum, on_tick):
        """Straight to `target` at `speed`; False when halted on the way."""
        self.vacuum = vacuum
        dt = 0.01
        while not self._halt.is_set():
            d = target - self.p
            dist = float(np.linalg.norm(d))
            step = speed * dt * self.time_scale
            if dist <= step:
                self.p = target.copy()
                self.clock += dist / speed
                break
            self.p = self.p + d / dist * step
            self.clock += step / speed
            time.sleep(dt)
            on_tick()
        self.vacuum = False
        return not self._halt.is_set()

    def clear(self):
        self._halt.clear()


# --- replace: the camera ----------------------------------------------------------------------
class Camera:
    """A synthetic RGB-D camera looking down at a grey table: depth by ray-plane intersection."""

    WIDTH, HEIGHT, FX, FY = 640, 480, 554.0, 554.0
    EYE = np.array([0.12, 0.0, 1.40])

    def __init__(self):
        # C looks from EYE towards the table centre: z forward, x right, y down
        target = np.array([0.55, 0.0, 0.75])
        z = target - self.EYE
        z /= np.linalg.norm(z)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        self.R_BC = np.stack([x, y, z], axis=1)

    def pose(self):
        w = math.sqrt(max(0.0, 1.0 + np.trace(self.R_BC))) / 2
        r = self.R_BC
        return self.EYE, (w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w))

    def capture(self):
        u, v = np.meshgrid(np.arange(self.WIDTH) + 0.5, np.arange(self.HEIGHT) + 0.5)
        rays_c = np.stack([(u - self.WIDTH / 2) / self.FX, (v - self.HEIGHT / 2) / self.FY, np.ones_like(u)], -1)
        rays_b = rays_c @ self.R_BC.T
        t_table = (0.75 - self.EYE[2]) / rays_b[..., 2]
        hit = self.EYE + rays_b * t_table[..., None]
        on_table = (np.abs(hit[..., 0] - 0.55) < 0.165) & (np.abs(hit[..., 1]) < 0.255) & (t_table > 0)
        t_floor = (0.0 - self.EYE[2]) / rays_b[..., 2]
        depth = np.where(on_table, t_table, t_floor).astype(np.float32)  # along the ray = z in C (z = 1)
        rgb = np.where(on_table[..., None], np.uint8(230), np.uint8(90)).astype(np.uint8)
        rgb = np.broadcast_to(rgb, (self.HEIGHT, self.WIDTH, 3)).copy()
        return rgb, depth


# --- the contract -----------------------------------------------------------------------------
def _vec(v, out):
    out.x, out.y, out.z = float(v[0]), float(v[1]), float(v[2])


def _finite(*xs):
    return all(math.isfinite(x) for x in xs)


class Driver(pb_grpc.RobotDriverServicer):
    def __init__(self, lease_ms=200, time_scale=20.0):
        self.arm = Arm(time_scale)
        self.camera = Camera()
        self.lease_s = lease_ms / 1000.0
        self.lock = threading.Lock()  # state below
        self.epoch = 1
        self.fault = ""
        self.estopped = False
        self.moving = False
        self.contact = time.monotonic()
        self._quit = threading.Event()
        threading.Thread(target=self._watchdog, daemon=True).start()

    # every call renews the lease
    def _touch(self):
        self.contact = time.monotonic()

    def _watchdog(self):
        while not self._quit.wait(0.002):
            quiet = time.monotonic() - self.contact
            if self.moving and quiet > self.lease_s:
                self.arm.halt()  # tool halted, vacuum off
                with self.lock:
                    if not self.fault:
                        self.fault = (f"watchdog: no word from the client for {int(quiet * 1000)} ms "
                                      f"(lease {int(self.lease_s * 1000)} ms): tool halted, vacuum off")
                        self.epoch += 1

    def _state(self):
        s = pb.DriverState()
        with self.lock:
            s.estopped, s.fault, s.epoch, s.moving = self.estopped, self.fault, self.epoch, self.moving
            s.ready = not self.estopped and not self.fault
        _vec(self.arm.p, s.X_BTool.p)
        s.X_BTool.qw, s.X_BTool.qx = 0.0, 1.0  # the tool points down: 180 degrees about x
        s.time_s = self.arm.clock
        s.vacuum_on = self.arm.vacuum
        return s

    def GetInfo(self, request, context):
        self._touch()
        info = pb.DriverInfo(driver_version=VERSION, base_frame="template_base", max_tool_speed_mps=Arm.MAX_SPEED,
                             has_vacuum=True, lease_ms=int(self.lease_s * 1000), max_frame_bytes=64 << 20)
        _vec(Arm.WORKSPACE[0], info.workspace_min_B)
        _vec(Arm.WORKSPACE[1], info.workspace_max_B)
        c = self.camera
        info.camera.width, info.camera.height = c.WIDTH, c.HEIGHT
        info.camera.fx, info.camera.fy, info.camera.cx, info.camera.cy = c.FX, c.FY, c.WIDTH / 2, c.HEIGHT / 2
        eye, q = c.pose()
        _vec(eye, info.X_BC.p)
        info.X_BC.qw, info.X_BC.qx, info.X_BC.qy, info.X_BC.qz = q
        with self.lock:
            info.epoch = self.epoch
        return info

    def GetState(self, request, context):
        self._touch()
        return self._state()

    def Heartbeat(self, request, context):
        self._touch()
        return self._state()

    def Reset(self, request, context):
        self._touch()
        with self.lock:
            if self.estopped or self.fault:
                context.abort(grpc.StatusCode.FAILED_PRECONDITION,
                              f"latched ({self.fault or 'stop'}): ClearFault first; Reset never clears it")
        if not self.arm.move(Arm.HOME, 0.25, False, self._touch):  # homing; the table stays as it is
            context.abort(grpc.StatusCode.ABORTED, "homing halted")
        with self.lock:
            self.epoch += 1
        return self._state()

    def Capture(self, request, context):
        self._touch()
        rgb, depth = self.camera.capture()
        f = pb.Frame(width=Camera.WIDTH, height=Camera.HEIGHT, rgb=rgb.tobytes(), depth=depth.astype("<f4").tobytes(),
                     timestamp_s=self.arm.clock)
        f.intrinsics.CopyFrom(self.GetInfo(None, context).camera)
        f.X_BC.CopyFrom(self.GetInfo(None, context).X_BC)
        with self.lock:
            f.epoch = self.epoch
        return f

    def _run(self, request, context, targets):
        """Streams a path's progress; targets: [(p, speed, vacuum)]."""
        def done(code, message="", n=0, seconds=0.0):
            p = pb.PathProgress(path_id=request.path_id, done=True, code=code, message=message, waypoints_done=n,
                                seconds=seconds, time_s=self.arm.clock)
            _vec(self.arm.p, p.X_BTool.p)
            p.X_BTool.qx = 1.0
            return p
        with self.lock:
            if request.epoch != self.epoch:
                yield done(pb.PATH_STALE_EPOCH, f"planned in epoch {request.epoch}, the driver is in epoch "
                                                f"{self.epoch}: read the state and plan from the current pose")
                return
            if self.fault:
                yield done(pb.PATH_FAULT, "a fault is latched: " + self.fault)
                return
            if self.estopped:
                yield done(pb.PATH_STOPPED, "the robot is stopped (latched): ClearFault clears it")
                return
        lo, hi = Arm.WORKSPACE
        for i, (p, speed, _) in enumerate(targets):
            if not (_finite(*p, speed) and 0 < speed <= Arm.MAX_SPEED):
                yield done(pb.PATH_INVALID, f"waypoints[{i}]: a non-finite number, or speed {speed} outside "
                                            f"(0, {Arm.MAX_SPEED}]")
                return
            if not (np.all(p >= lo) and np.all(p <= hi)):
                yield done(pb.PATH_UNREACHABLE, f"waypoints[{i}] at {p.tolist()} m is outside the workspace")
                return
        start, n = self.arm.clock, 0
        self.moving = True
        result = {}

        def work():
            for p, speed, vacuum in targets:
                if not self.arm.move(p, speed, vacuum, lambda: None):
                    result["halted"] = True
                    return
                result["n"] = result.get("n", 0) + 1
        t = threading.Thread(target=work)
        t.start()
        while t.is_alive():
            t.join(PROGRESS_S)
            p = pb.PathProgress(path_id=request.path_id, waypoints_done=result.get("n", 0), time_s=self.arm.clock)
            _vec(self.arm.p, p.X_BTool.p)
            p.X_BTool.qx = 1.0
            yield p
        self.moving = False
        n = result.get("n", 0)
        if result.get("halted"):
            with self.lock:
                code, message = (pb.PATH_FAULT, self.fault) if self.fault else (pb.PATH_STOPPED, "stopped")
        else:
            code, message = pb.PATH_OK, ""
        last = done(code, message, n, self.arm.clock - start)
        last.state.CopyFrom(self._state())  # saves the client a GetState
        yield last

    def ExecutePath(self, request, context):
        self._touch()
        targets = [(np.array([w.p_B.x, w.p_B.y, w.p_B.z]), w.speed_mps, w.vacuum_on) for w in request.waypoints]
        if not targets:
            yield pb.PathProgress(path_id=request.path_id, done=True, code=pb.PATH_INVALID, message="no waypoints")
            return
        yield from self._run(request, context, targets)

    def Retract(self, request, context):
        self._touch()
        yield from self._run(request, context, [(Arm.HOME, 0.5, False)])

    def Stop(self, request, context):
        self._touch()
        self.arm.halt()
        with self.lock:
            self.estopped = True
        return self._state()

    def ClearFault(self, request, context):
        self._touch()
        if self.moving:
            context.abort(grpc.StatusCode.FAILED_PRECONDITION, "the arm is still moving: Stop, then ClearFault")
        self.arm.clear()
        with self.lock:
            self.fault, self.estopped = "", False
            self.epoch += 1
        return self._state()

    # EvalTruth: left unimplemented, as a real robot's driver does (grpc answers UNIMPLEMENTED).


def serve(address, lease_ms=200, time_scale=20.0):
    """Starts the driver; returns (server, port)."""
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=16),
                         options=[("grpc.max_send_message_length", 64 << 20),
                                  ("grpc.max_receive_message_length", 64 << 20),
                                  ("grpc.keepalive_time_ms", 10000), ("grpc.keepalive_timeout_ms", 5000)])
    pb_grpc.add_RobotDriverServicer_to_server(Driver(lease_ms, time_scale), server)
    port = server.add_insecure_port(address)
    if port == 0:
        raise SystemExit(f"cannot listen on {address}")
    server.start()
    return server, port


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--address", default="127.0.0.1:50061")
    parser.add_argument("--lease-ms", type=int, default=200)
    parser.add_argument("--time-scale", type=float, default=20.0, help="the stand-in arm runs this much faster than real time")
    args = parser.parse_args()
    if not 10 <= args.lease_ms <= 10000:
        parser.error(f"--lease-ms = {args.lease_ms}: must be in [10, 10000]")
    server, port = serve(args.address, args.lease_ms, args.time_scale)
    print(f"robot_driver_template: {args.address} on port {port}", flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    stop.wait()
    server.stop(1)


if __name__ == "__main__":
    main()
