"""The EnvService client behind cleanarena.make (see the package docstring)."""
import queue

import numpy as np
import grpc

from cleanarena.v1 import env_service_pb2 as pb
from cleanarena.v1 import env_service_pb2_grpc as pb_grpc

try:  # follow Gymnasium when it is there, without depending on it
    import gymnasium

    _Base = gymnasium.Env
    from gymnasium import spaces as _spaces
    from gymnasium.vector import VectorEnv as _VectorBase
except ImportError:  # pragma: no cover - exercised where gymnasium is absent
    gymnasium = None
    _Base = object
    _VectorBase = object
    _spaces = None


class Box:
    """Gymnasium's Box, light: bounds, shape and dtype."""

    def __init__(self, low, high, shape, dtype):
        self.low, self.high, self.shape, self.dtype = low, high, tuple(shape), np.dtype(dtype)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and x.dtype == self.dtype and bool(np.all(x >= self.low) and np.all(x <= self.high))

    def __repr__(self):
        return f"Box({self.low}, {self.high}, {self.shape}, {self.dtype})"


class Discrete:
    """Gymnasium's Discrete, light: the integers [0, n)."""

    def __init__(self, n):
        self.n = int(n)
        self.shape = ()
        self.dtype = np.dtype(np.int64)

    def contains(self, x):
        return isinstance(x, (int, np.integer)) and 0 <= int(x) < self.n

    def sample(self, mask=None):
        rng = np.random.default_rng()
        if mask is not None:
            return int(rng.choice(np.flatnonzero(mask)))
        return int(rng.integers(self.n))

    def __repr__(self):
        return f"Discrete({self.n})"


class MultiDiscrete:
    """Gymnasium's MultiDiscrete, light: one Discrete(nvec[i]) per env."""

    def __init__(self, nvec):
        self.nvec = np.asarray(nvec, dtype=np.int64)
        self.shape = self.nvec.shape
        self.dtype = np.dtype(np.int64)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all((x >= 0) & (x < self.nvec)))

    def sample(self):
        return np.random.default_rng().integers(self.nvec)

    def __repr__(self):
        return f"MultiDiscrete({self.nvec.tolist()})"


class DictSpace(dict):
    """Gymnasium's Dict, light."""

    def contains(self, x):
        return all(k in x and s.contains(x[k]) for k, s in self.items())


_OBSERVATION = ("class_probs", "tool_cell", "observed")
_DTYPES = {name: np.dtype(name).newbyteorder("<") for name in ("uint8", "int32", "int64", "float32", "float64")}


_PROBS_ENCODINGS = ("float32", "float16", "uint8")


def _probs(t, encoding):
    """class_probs as float32, from the session's encoding (docs/protocol.md#compact-observations):
    float32 a read-only view of the reply's bytes; float16 widened; uint8 fixed point q / 255."""
    if t.dtype != encoding:
        raise ValueError(f"server reply: class_probs is {t.dtype!r}, the session's encoding is {encoding!r}")
    if encoding == "float32":
        return _array(t)
    raw = np.frombuffer(t.data, dtype=np.dtype("<f2") if encoding == "float16" else np.uint8).reshape(t.shape)
    out = raw.astype(np.float32)
    if encoding == "uint8":
        out /= np.float32(255.0)
    out.flags.writeable = False
    return out


def _array(t):
    """A read-only numpy view of a Tensor's bytes (no per-element copy)."""
    dtype = _DTYPES.get(t.dtype)
    if dtype is None:
        raise ValueError(f"server reply: tensor dtype {t.dtype!r} is not one of {sorted(_DTYPES)}")
    return np.frombuffer(t.data, dtype=dtype).reshape(t.shape)


def _space(s, batch=()):
    shape = tuple(batch) + tuple(s.shape)
    if _spaces is not None:
        return _spaces.Box(low=s.low, high=s.high, shape=shape, dtype=np.dtype(s.dtype))
    return Box(s.low, s.high, shape, s.dtype)


def _observation_space(spec, batch=()):
    parts = {k: _space(getattr(spec, k), batch) for k in _OBSERVATION}
    return _spaces.Dict(parts) if _spaces is not None else DictSpace(parts)


def _action_space(spec, num_envs=None):
    if num_envs is None:
        return _spaces.Discrete(spec.num_actions) if _spaces is not None else Discrete(spec.num_actions)
    nvec = [spec.num_actions] * num_envs
    return _spaces.MultiDiscrete(nvec) if _spaces is not None else MultiDiscrete(nvec)


_INFO = ("action_mask", "cell_transitions", "changed_fraction", "travel_m", "action_seconds", "actions_taken", "reset")


class _Batch:
    """A Results message as arrays with a leading N axis."""

    def __init__(self, r, num_envs, probs_encoding="float32"):
        if r.num_envs != num_envs or tuple(r.class_probs.shape[:1]) != (num_envs,):
            raise ValueError(f"server reply: {r.num_envs} results of shape {tuple(r.class_probs.shape)}, "
                             f"expected {num_envs}")
        self.obs = {k: _array(getattr(r, k)) for k in _OBSERVATION if k != "class_probs"}
        self.obs["class_probs"] = _probs(r.class_probs, probs_encoding)
        self.reward = _array(r.reward)
        self.terminated = _array(r.terminated).astype(bool)
        self.truncated = _array(r.truncated).astype(bool)
        self.info = {k: _array(getattr(r, k)) for k in _INFO}
        self.info["reset"] = self.info["reset"].astype(bool)
        available = (_array(r.privileged_available).astype(bool) if r.HasField("privileged_available")
                     else np.ones(num_envs, dtype=bool))
        self.info["privileged"] = {"dirt_fraction": _array(r.privileged_dirt_fraction),
                                   "table_clean": _array(r.privileged_table_clean).astype(bool),
                                   "available": available}
        # "" unless env i's robot failed: its episode then ended truncated, and this says why
        self.fault = list(r.fault) if len(r.fault) == num_envs else [""] * num_envs
        self.info["fault"] = np.array(self.fault, dtype=object)
        self.image = _array(r.image) if r.HasField("image") else None

    def env(self, i):
        """Env i's observation and info, Gymnasium's single-env types."""
        obs = {k: v[i, ...] for k, v in self.obs.items()}  # [i, ...]: tool_cell stays a 0-d array
        info = {k: v[i, ...] for k, v in self.info.items() if k not in ("privileged", "fault")}
        for k in ("changed_fraction", "travel_m", "action_seconds"):
            info[k] = float(info[k])
        info["actions_taken"] = int(info["actions_taken"])
        info["reset"] = bool(info["reset"])
        info["privileged"] = {k: v[i].item() for k, v in self.info["privileged"].items()}
        info["fault"] = self.fault[i]
        return obs, info


# "robot": the robot the server's operator named (serve --robot-driver); one env, one session at a time
_FIDELITY = {"physics": pb.PHYSICS, "grid": pb.GRID, "robot": pb.ROBOT}
_AUTORESET = {"disabled": pb.AUTORESET_DISABLED, "next_step": pb.NEXT_STEP, "same_step": pb.SAME_STEP}


class _Session:
    def __init__(self, scenario, address, fidelity, seed, num_envs, autoreset, mode, token, timeout,
                 send_images=False, root_certificates=None, server_name=None, stream=False,
                 certificate_chain=None, private_key=None, probs_encoding="float32", record=False):
        if probs_encoding not in _PROBS_ENCODINGS:
            raise ValueError(f"probs_encoding = {probs_encoding!r}: must be one of {list(_PROBS_ENCODINGS)}")
        if fidelity not in _FIDELITY:
            raise ValueError(f"fidelity = {fidelity!r}: must be one of {sorted(_FIDELITY)}")
        if autoreset not in _AUTORESET:
            raise ValueError(f"autoreset = {autoreset!r}: must be one of {sorted(_AUTORESET)}")
        if (certificate_chain is None) != (private_key is None):
            raise ValueError("certificate_chain and private_key: give both or neither")
        if certificate_chain is not None and root_certificates is None:
            raise ValueError("certificate_chain: needs root_certificates (a client certificate is only sent over TLS)")
        options = [("grpc.max_receive_message_length", -1)]  # image replies are large
        if root_certificates is not None:
            if server_name:
                options.append(("grpc.ssl_target_name_override", server_name))
            credentials = grpc.ssl_channel_credentials(root_certificates=root_certificates, private_key=private_key,
                                                       certificate_chain=certificate_chain)
            self.channel = grpc.secure_channel(address, credentials, options=options)
        else:
            self.channel = grpc.insecure_channel(address, options=options)
        self.stub = pb_grpc.EnvServiceStub(self.channel)
        self.metadata = (("authorization", f"Bearer {token}"),) if token else None
        self.timeout = timeout
        req = pb.CreateSessionRequest(seed=seed, fidelity=_FIDELITY[fidelity], num_envs=num_envs,
                                      autoreset=_AUTORESET[autoreset], observation_mode=mode,
                                      send_images=send_images, probs_encoding=probs_encoding, record=bool(record))
        if isinstance(scenario, str):
            req.scenario_name = scenario
        elif isinstance(scenario, tuple):
            if len(scenario) != 2 or not isinstance(scenario[0], str) or not isinstance(scenario[1], int) or scenario[1] < 0:
                raise ValueError(f"scenario = {scenario!r}: a family's scenario is (family name, seed >= 0)")
            req.family_scenario.family, req.family_scenario.seed = scenario
        else:
            req.scenario.CopyFrom(scenario)
        resp = self.call("CreateSession", req)
        self.id, self.spec, self.num_envs = resp.session_id, resp.spec, resp.num_envs
        self.probs_encoding = resp.spec.class_probs_encoding or "float32"  # a server from before encodings says nothing
        self.autoreset = autoreset
        self.stream, self._requests, self._replies = stream, None, None

    def call(self, method, req):
        return getattr(self.stub, method)(req, timeout=self.timeout, metadata=self.metadata)

    def reset(self, seeds):
        return _Batch(self.call("Reset", pb.ResetRequest(session_id=self.id, seeds=seeds)).results, self.num_envs,
                      self.probs_encoding)

    def step(self, actions):
        req = pb.StepRequest(session_id=self.id, actions=actions)
        if not self.stream:
            return _Batch(self.call("Step", req).results, self.num_envs, self.probs_encoding)
        if self._replies is None:  # one StepStream for the session's steps, opened on first use
            self._requests = queue.SimpleQueue()
            self._replies = self.stub.StepStream(iter(self._requests.get, None), metadata=self.metadata)
        self._requests.put(req)
        try:
            return _Batch(next(self._replies).results, self.num_envs, self.probs_encoding)
        except grpc.RpcError:
            # the server ended the stream with this status (the session lives on): let go of
            # the old request stream; the next step opens a new one
            self._requests.put(None)
            self._replies = None
            raise

    def close(self):
        if self._replies is not None:
            self._requests.put(None)  # ends the request stream
            self._replies.cancel()
            self._replies = None
        if self.channel is not None:
            try:
                self.call("CloseSession", pb.SessionRequest(session_id=self.id))
            except grpc.RpcError:
                pass  # already reaped or the server is gone: nothing left to free
            self.channel.close()
            self.channel = None


def _autoreset_mode(name):
    """Gymnasium's AutoresetMode when gymnasium is importable, else its value as a string."""
    value = {"next_step": "NextStep", "same_step": "SameStep", "disabled": "Disabled"}[name]
    try:
        from gymnasium.vector import AutoresetMode
        return AutoresetMode(value)
    except ImportError:
        return value


class _SessionOwner:
    """close() ends the server session; usable as a context manager."""

    closed = False

    def close(self):
        self._session.close()
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class CleanArenaEnv(_SessionOwner, _Base):
    """One remote env with Gymnasium's API (reset, step, spaces, render, close)."""

    # one frame per action (render()), whatever the action's duration: played back at 1 frame/s
    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(self, session, render_mode=None):
        self._session = session
        self.render_mode = render_mode
        spec = session.spec
        self.action_space = _action_space(spec)
        self.observation_space = _observation_space(spec)
        self.stop_action = spec.num_actions - 1
        self.spec_proto = spec
        self._image = None

    def reset(self, *, seed=None, options=None):
        if _Base is not object:
            super().reset(seed=seed)
        b = self._session.reset([] if seed is None else [int(seed)])
        self._image = b.image
        return b.env(0)

    def step(self, action):
        b = self._session.step([int(action)])
        self._image = b.image
        obs, info = b.env(0)
        return obs, float(b.reward[0]), bool(b.terminated[0]), bool(b.truncated[0]), info

    def render(self):
        """The camera frame the latest observation was perceived from, uint8 [H, W, 3] sRGB
        (render_mode "rgb_array", physics fidelity); None without a render mode."""
        return None if self._image is None else self._image[0]


class CleanArenaVectorEnv(_SessionOwner, _VectorBase):
    """N remote envs of one vector session, stepped in one call (the server spreads them over
    its cores). A gymnasium.vector.VectorEnv where gymnasium is importable (so its vector
    wrappers apply): arrays gain a leading N axis, infos are a dict of arrays, and finished
    envs reset by the session's autoreset mode."""

    def __init__(self, session, render_mode=None):
        self._session = session
        self.render_mode = render_mode
        self.num_envs = session.num_envs
        spec = session.spec
        self.single_action_space = _action_space(spec)
        self.single_observation_space = _observation_space(spec)
        self.action_space = _action_space(spec, self.num_envs)
        self.observation_space = _observation_space(spec, (self.num_envs,))
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": 1,
                         "autoreset_mode": _autoreset_mode(session.autoreset)}
        self.stop_action = spec.num_actions - 1
        self.spec_proto = spec
        self._image = None

    def reset(self, *, seed=None, options=None):
        if _VectorBase is not object:
            super().reset(seed=seed)
        b = self._session.reset([] if seed is None else [int(seed) + i for i in range(self.num_envs)])
        self._image = b.image
        return b.obs, b.info

    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,):
            raise ValueError(f"actions: shape {actions.shape}, expected ({self.num_envs},)")
        b = self._session.step(actions.astype(np.int64).tolist())
        self._image = b.image
        return b.obs, b.reward, b.terminated, b.truncated, b.info

    def render(self):
        """The N camera frames, uint8 [N, H, W, 3] (render_mode "rgb_array"), else None."""
        return self._image


def make(scenario="paper-env-1", address="127.0.0.1:50051", fidelity="physics", seed=0, num_envs=1,
         autoreset="disabled", observation_mode="retract", token=None, timeout=60.0, render_mode=None,
         root_certificates=None, server_name=None, stream=False, certificate_chain=None, private_key=None,
         probs_encoding="float32", record=False):
    """An env (num_envs = 1) or a vector env over a server session.

    record=True: the server records every finished episode (robomimic's HDF5 layout) in the
    directory its operator gave (serve --record-dir), one directory per session; a server that
    records nothing refuses with FAILED_PRECONDITION (docs/recording.md).

    probs_encoding: how class_probs travels — "float32" (4 bytes a value), "float16" (2) or
    "uint8" (1: q / 255, each cell's row summing to exactly 1); observations are float32 either way.

    scenario: a shipped scenario's name, a cleanarena.v1.Scenario message, or (family, seed) for
    scenario `seed` of a shipped scenario family, drawn on the server (docs/scenarios.md#families:
    seeds [0, train_seeds) are the train split, the rest up to train_seeds + test_seeds the test
    split; `cleanarena scenarios` lists the families). render_mode
    "rgb_array" (physics only) has the server send camera frames for render(). TLS: pass the
    server's CA as root_certificates (PEM bytes), server_name when its certificate names
    another host, and certificate_chain and private_key (PEM bytes) for a server that requires
    client certificates. stream=True steps over one StepStream instead of a call per step: faster for
    large vector envs (benchmarks/python_client_bench.py), but steps then have no per-call
    timeout. Raises grpc.RpcError with the server's status (INVALID_ARGUMENT, NOT_FOUND,
    ...) and message, ValueError for bad arguments here."""
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode = {render_mode!r}: must be None or 'rgb_array'")
    session = _Session(scenario, address, fidelity, seed, num_envs, autoreset, observation_mode, token, timeout,
                       send_images=render_mode == "rgb_array", root_certificates=root_certificates,
                       server_name=server_name, stream=stream, certificate_chain=certificate_chain,
                       private_key=private_key, probs_encoding=probs_encoding, record=record)
    cls = CleanArenaEnv if num_envs == 1 else CleanArenaVectorEnv
    return cls(session, render_mode=render_mode)


# gymnasium.make(GYMNASIUM_ID, address=..., fidelity=..., ...) gives the same env as make(), with
# Gymnasium's own wrappers around it (order enforcing, the passive env checker)
GYMNASIUM_ID = "cleanarena/CleanArena-v1"
if gymnasium is not None and GYMNASIUM_ID not in gymnasium.registry:
    gymnasium.register(id=GYMNASIUM_ID, entry_point=make)
