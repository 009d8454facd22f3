"""The EnvService client behind cleanarena.make (see the package docstring)."""
import numpy as np
import grpc

from cleanarena.v1 import env_service_pb2 as pb
from cleanarena.v1 import env_service_pb2_grpc as pb_grpc

try:  # follow Gymnasium when it is there, without depending on it
    import gymnasium

    _Base = gymnasium.Env
    from gymnasium import spaces as _spaces
except ImportError:  # pragma: no cover - exercised where gymnasium is absent
    gymnasium = None
    _Base = object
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


class DictSpace(dict):
    """Gymnasium's Dict, light."""

    def contains(self, x):
        return all(k in x and s.contains(x[k]) for k, s in self.items())


def _array(t):
    return np.frombuffer(t.data, dtype=np.dtype(t.dtype).newbyteorder("<")).reshape(tuple(t.shape))


def _space(s):
    if _spaces is not None:
        return _spaces.Box(low=s.low, high=s.high, shape=tuple(s.shape), dtype=np.dtype(s.dtype))
    return Box(s.low, s.high, s.shape, s.dtype)


def _observation(r):
    return {
        "class_probs": _array(r.class_probs),
        "tool_cell": np.asarray(r.tool_cell, dtype=np.int32),
        "observed": _array(r.observed),
    }


def _info(r):
    return {
        "action_mask": _array(r.action_mask),
        "cell_transitions": _array(r.cell_transitions),
        "changed_fraction": r.changed_fraction,
        "travel_m": r.travel_m,
        "action_seconds": r.action_seconds,
        "actions_taken": r.actions_taken,
        "privileged": {"dirt_fraction": r.privileged_dirt_fraction, "table_clean": r.privileged_table_clean},
    }


_FIDELITY = {"physics": pb.PHYSICS, "grid": pb.GRID}
_AUTORESET = {"disabled": pb.AUTORESET_DISABLED, "next_step": pb.NEXT_STEP, "same_step": pb.SAME_STEP}


class _Session:
    def __init__(self, scenario, address, fidelity, seed, num_envs, autoreset, mode, token, timeout):
        if fidelity not in _FIDELITY:
            raise ValueError(f"fidelity = {fidelity!r}: must be one of {sorted(_FIDELITY)}")
        if autoreset not in _AUTORESET:
            raise ValueError(f"autoreset = {autoreset!r}: must be one of {sorted(_AUTORESET)}")
        self.channel = grpc.insecure_channel(address)
        self.stub = pb_grpc.EnvServiceStub(self.channel)
        self.metadata = (("authorization", f"Bearer {token}"),) if token else None
        self.timeout = timeout
        req = pb.CreateSessionRequest(seed=seed, fidelity=_FIDELITY[fidelity], num_envs=num_envs,
                                      autoreset=_AUTORESET[autoreset], observation_mode=mode)
        if isinstance(scenario, str):
            req.scenario_name = scenario
        else:
            req.scenario.CopyFrom(scenario)
        resp = self.call("CreateSession", req)
        self.id, self.spec, self.num_envs = resp.session_id, resp.spec, resp.num_envs

    def call(self, method, req):
        return getattr(self.stub, method)(req, timeout=self.timeout, metadata=self.metadata)

    def close(self):
        if self.channel is not None:
            try:
                self.call("CloseSession", pb.SessionRequest(session_id=self.id))
            except grpc.RpcError:
                pass  # already reaped or the server is gone: nothing left to free
            self.channel.close()
            self.channel = None


class _SessionOwner:
    """close() ends the server session; usable as a context manager."""

    def close(self):
        self._session.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class CleanArenaEnv(_SessionOwner, _Base):
    """One remote env with Gymnasium's API (reset, step, spaces, render, close)."""

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self, session):
        self._session = session
        spec = session.spec
        self.action_space = _spaces.Discrete(spec.num_actions) if _spaces is not None else Discrete(spec.num_actions)
        parts = {"class_probs": _space(spec.class_probs), "tool_cell": _space(spec.tool_cell),
                 "observed": _space(spec.observed)}
        self.observation_space = _spaces.Dict(parts) if _spaces is not None else DictSpace(parts)
        self.stop_action = spec.num_actions - 1
        self.spec_proto = spec

    def reset(self, *, seed=None, options=None):
        if _Base is not object:
            super().reset(seed=seed)
        req = pb.ResetRequest(session_id=self._session.id)
        if seed is not None:
            req.seeds.append(int(seed))
        r = self._session.call("Reset", req).results[0]
        return _observation(r), _info(r)

    def step(self, action):
        r = self._session.call("Step", pb.StepRequest(session_id=self._session.id, actions=[int(action)])).results[0]
        return _observation(r), r.reward, r.terminated, r.truncated, _info(r)

    def render(self):
        return None  # images are not served by EnvService v1


class CleanArenaVectorEnv(_SessionOwner):
    """N remote envs of one vector session, stepped in one call; arrays gain a leading N axis."""

    def __init__(self, session):
        self._session = session
        self.num_envs = session.num_envs
        self.single_action_space = Discrete(session.spec.num_actions)

    def reset(self, *, seed=None, options=None):
        req = pb.ResetRequest(session_id=self._session.id)
        if seed is not None:
            req.seeds.extend(int(seed) + i for i in range(self.num_envs))
        results = self._session.call("Reset", req).results
        return self._stack(results)[0], [_info(r) for r in results]

    def step(self, actions):
        results = self._session.call("Step", pb.StepRequest(session_id=self._session.id,
                                                            actions=[int(a) for a in actions])).results
        obs, rewards, terminated, truncated = self._stack(results)
        return obs, rewards, terminated, truncated, [_info(r) for r in results]

    @staticmethod
    def _stack(results):
        obs = {k: np.stack([_observation(r)[k] for r in results]) for k in ("class_probs", "tool_cell", "observed")}
        return (obs, np.array([r.reward for r in results]), np.array([r.terminated for r in results]),
                np.array([r.truncated for r in results]))



def make(scenario="paper-env-1", address="127.0.0.1:50051", fidelity="physics", seed=0, num_envs=1,
         autoreset="disabled", observation_mode="retract", token=None, timeout=60.0):
    """An env (num_envs = 1) or a vector env over a server session. scenario: a shipped
    scenario's name or a cleanarena.v1.Scenario message. Raises grpc.RpcError with the
    server's status (INVALID_ARGUMENT, NOT_FOUND, ...) and message."""
    session = _Session(scenario, address, fidelity, seed, num_envs, autoreset, observation_mode, token, timeout)
    return CleanArenaEnv(session) if num_envs == 1 else CleanArenaVectorEnv(session)
