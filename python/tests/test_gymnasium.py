"""Gymnasium's own checker, wrappers and vector envs against the client, over a real server.

Gymnasium is not packaged in Debian 12; `scripts/dev test` puts an unmodified copy on PYTHONPATH
when it has one and sets CLEANARENA_REQUIRE_GYMNASIUM=1, so that these tests run (and fail, if
the import does) in every such run. Without it they are skipped, with the reason."""
import os
import warnings

import numpy as np
import pytest

if os.environ.get("CLEANARENA_REQUIRE_GYMNASIUM") == "1":
    import gymnasium  # noqa: F401  (must import: scripts/dev put it on PYTHONPATH)
else:
    pytest.importorskip("gymnasium", reason="gymnasium is not importable (see scripts/dev test)")

import gymnasium as gym  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

import cleanarena  # noqa: E402

BINARY = os.environ.get("CLEANARENA_BIN", "build/bin/cleanarena")


@pytest.fixture(scope="module")
def address():
    with cleanarena.LocalServer("--idle-timeout-s", "60", binary=BINARY) as server:
        yield server.address


def checked(env, **kwargs):
    """check_env, failing on any warning it raises (Gymnasium reports most findings as warnings)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, **kwargs)
    messages = [str(w.message) for w in caught
                # only gym.make'd envs have a spec; the registered id is tested below
                if "environment not having a spec" not in str(w.message)]
    assert messages == []


def test_check_env_grid(address):
    with cleanarena.make("paper-env-1", address=address, fidelity="grid") as env:
        assert isinstance(env, gym.Env)
        checked(env, skip_render_check=True)


def test_check_env_physics_with_render(address):
    with cleanarena.make("paper-env-2", address=address, fidelity="physics", render_mode="rgb_array") as env:
        checked(env)
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == tuple(env.spec_proto.image.shape) and frame.dtype == np.uint8


def test_registered_id_through_gymnasium_make(address):
    env = gym.make(cleanarena.GYMNASIUM_ID, address=address, fidelity="grid", scenario="paper-env-2")
    try:
        assert env.spec.id == cleanarena.GYMNASIUM_ID
        assert isinstance(env.unwrapped, cleanarena.CleanArenaEnv)
        obs, info = env.reset(seed=4)
        assert env.observation_space.contains(obs)
        obs, reward, terminated, truncated, info = env.step(3)
        assert env.observation_space.contains(obs) and not terminated
    finally:
        env.close()


def test_time_limit_and_episode_statistics(address):
    with cleanarena.make("paper-env-1", address=address, fidelity="grid") as inner:
        env = gym.wrappers.RecordEpisodeStatistics(gym.wrappers.TimeLimit(inner, max_episode_steps=5))
        env.reset(seed=2)
        rewards = []
        for t in range(5):
            obs, reward, terminated, truncated, info = env.step(10 + t)
            rewards.append(reward)
            assert not terminated
            assert truncated == (t == 4)  # the wrapper's limit, well before the server's
        assert info["episode"]["l"] == 5
        assert info["episode"]["r"] == pytest.approx(sum(rewards))


def test_flatten_observation(address):
    with cleanarena.make("paper-env-1", address=address, fidelity="grid") as inner:
        env = gym.wrappers.FlattenObservation(inner)
        obs, info = env.reset(seed=0)
        n, k = inner.observation_space["class_probs"].shape
        assert obs.shape == (gym.spaces.flatdim(inner.observation_space),) == (n * k + 1 + n,)
        assert env.observation_space.contains(obs.astype(env.observation_space.dtype))
        obs, *_ = env.step(7)
        assert obs.shape == (n * k + 1 + n,)


def run_fixed_actions(venv, steps):
    """Rewards of a fixed action sequence (one STOP in env 1 at step 2: an autoreset)."""
    venv.reset(seed=10)
    out = []
    for t in range(steps):
        actions = np.array([(7 * t + 3 * i) % 135 for i in range(venv.num_envs)])
        if t == 2:
            actions[1] = 135  # STOP
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        assert venv.observation_space.contains(obs)
        out.append(np.asarray(rewards, dtype=np.float64))
    return np.array(out)


def test_sync_vector_env_of_clients_equals_a_server_vector_session(address):
    """Gymnasium's SyncVectorEnv over three single clients and one three-env server session,
    both with next-step autoreset and seeds 10, 11, 12: the same rewards, step for step."""
    sync = gym.vector.SyncVectorEnv([lambda: cleanarena.make("paper-env-1", address=address, fidelity="grid")
                                     for _ in range(3)])
    try:
        assert sync.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
        theirs = run_fixed_actions(sync, 6)
    finally:
        sync.close()
    with cleanarena.make("paper-env-1", address=address, fidelity="grid", num_envs=3, autoreset="next_step") as venv:
        assert isinstance(venv, gym.vector.VectorEnv)
        assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
        ours = run_fixed_actions(venv, 6)
    assert theirs.shape == ours.shape == (6, 3)
    np.testing.assert_array_equal(theirs, ours)
    assert theirs[3, 1] == 0.0  # the autoreset step after STOP


def test_sync_vector_env_physics(address):
    sync = gym.vector.SyncVectorEnv([lambda: cleanarena.make("paper-env-1", address=address, fidelity="physics")
                                     for _ in range(2)])
    try:
        obs, infos = sync.reset(seed=0)
        assert obs["class_probs"].shape == (2, 135, 3)
        obs, rewards, terminated, truncated, infos = sync.step(np.array([60, 61]))
        assert rewards.shape == (2,) and not terminated.any()
        assert sync.observation_space.contains(obs)
    finally:
        sync.close()


def test_vector_wrappers_on_a_server_session(address):
    with cleanarena.make("paper-env-2", address=address, fidelity="grid", num_envs=4, autoreset="next_step") as venv:
        env = gym.wrappers.vector.RecordEpisodeStatistics(venv)
        env.reset(seed=0)
        totals = np.zeros(4)
        for t in range(3):
            obs, rewards, terminated, truncated, infos = env.step(np.array([t, t + 10, t + 20, t + 30]))
            totals += rewards
        obs, rewards, terminated, truncated, infos = env.step(np.full(4, 135))  # all STOP
        assert terminated.all()
        assert infos["_episode"].all()
        np.testing.assert_allclose(infos["episode"]["r"], totals + rewards)
        np.testing.assert_array_equal(infos["episode"]["l"], np.full(4, 4))
