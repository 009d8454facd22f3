"""cleanarena's Python client: Gymnasium-style environments served by `cleanarena serve`.

    import cleanarena
    with cleanarena.make("paper-env-1", address="127.0.0.1:50051", fidelity="grid") as env:
        obs, info = env.reset(seed=0)
        obs, reward, terminated, truncated, info = env.step(env.action_space.n - 1)  # STOP

Observations are dicts of read-only numpy arrays mapped straight from the reply's bytes:
  class_probs (n, k) float32, P(s_i = j); tool_cell () int32; observed (n,) uint8.
info carries action_mask (n + 1,) uint8, cell_transitions (k, k) int32 (the acted cell's
observed pixel transitions), changed_fraction, travel_m, action_seconds, actions_taken, reset,
and the privileged ground truth under info["privileged"] (evaluation only).

make(..., num_envs=N) gives a vector env over one server session: the same arrays with a
leading N axis, infos as a dict of arrays, Gymnasium's autoreset modes ("next_step",
"same_step", "disabled"); stream=True steps it over one StepStream. render_mode="rgb_array" (physics) has the server send the camera
frames: env.render() -> uint8 (H, W, 3). TLS: root_certificates=<PEM bytes>; bearer token:
token="...".

Needs Debian's python3-grpcio, python3-protobuf and python3-numpy (/usr/bin/python3) and the
stubs `scripts/dev build` generates into build/python (put it on PYTHONPATH). When gymnasium is
importable the env subclasses gymnasium.Env (the vector env gymnasium.vector.VectorEnv) and
uses its spaces, so Gymnasium's wrappers and vector envs apply, and
gymnasium.make("cleanarena/CleanArena-v1", address=..., fidelity=...) makes one; otherwise light
equivalents.
"""
import pkgutil

__path__ = pkgutil.extend_path(__path__, __name__)  # the generated stubs live in build/python

from cleanarena.client import GYMNASIUM_ID, CleanArenaEnv, CleanArenaVectorEnv, make  # noqa: E402
from cleanarena.local import LocalServer  # noqa: E402

__all__ = ["GYMNASIUM_ID", "CleanArenaEnv", "CleanArenaVectorEnv", "LocalServer", "make"]
