"""The Python client against a real `cleanarena serve` started by the test."""
import os
import re
import subprocess

import grpc
import numpy as np
import pytest

import cleanarena


@pytest.fixture(scope="module")
def server():
    binary = os.environ.get("CLEANARENA_BIN", "build/bin/cleanarena")
    proc = subprocess.Popen([binary, "serve", "--address", "127.0.0.1:0", "--idle-timeout-s", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    m = re.search(r"port (\d+)", line)
    assert m, f"server did not start: {line!r} {proc.stderr.read() if proc.poll() is not None else ''}"
    yield f"127.0.0.1:{m.group(1)}"
    proc.terminate()
    assert proc.wait(timeout=10) == 0, "graceful shutdown on SIGTERM"


def test_episode_to_the_end_and_close(server):
    with cleanarena.make("paper-env-1", address=server, fidelity="grid") as env:
        obs, info = env.reset(seed=3)
        n = env.action_space.n - 1
        assert obs["class_probs"].shape == (n, 3) and obs["class_probs"].dtype == np.float32
        assert np.allclose(obs["class_probs"].sum(axis=1), 1.0, atol=1e-5)
        assert info["action_mask"].shape == (n + 1,)
        assert env.observation_space["class_probs"].contains(obs["class_probs"])
        total = 0.0
        for cell in range(10):
            obs, reward, terminated, truncated, info = env.step(cell)
            total += reward
            assert not terminated and not truncated
            assert info["cell_transitions"].shape == (3, 3)
        obs, reward, terminated, truncated, info = env.step(n)  # STOP
        assert terminated and reward == 0.0
        with pytest.raises(grpc.RpcError) as e:
            env.step(0)
        assert e.value.code() == grpc.StatusCode.FAILED_PRECONDITION


def test_same_seed_same_episode(server):
    def run():
        with cleanarena.make("paper-env-2", address=server, fidelity="grid") as env:
            env.reset(seed=11)
            return [env.step(a)[1] for a in (5, 6, 7, 40)]
    assert run() == run()


def test_bad_requests_get_their_status(server):
    with pytest.raises(grpc.RpcError) as e:
        cleanarena.make("no-such-scenario", address=server, fidelity="grid")
    assert e.value.code() == grpc.StatusCode.NOT_FOUND
    with cleanarena.make("paper-env-1", address=server, fidelity="grid") as env:
        env.reset(seed=0)
        with pytest.raises(grpc.RpcError) as e:
            env.step(10_000)
        assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT
        assert "actions[0] = 10000" in e.value.details()
        env.step(1)  # the session survived


def test_vector_session(server):
    with cleanarena.make("paper-env-1", address=server, fidelity="grid", num_envs=4, autoreset="next_step") as venv:
        obs, infos = venv.reset(seed=0)
        assert obs["class_probs"].shape == (4, 135, 3)
        obs, rewards, terminated, truncated, infos = venv.step([0, 1, 2, 135])
        assert rewards.shape == (4,) and terminated[3] and not terminated[0]
        obs, rewards, terminated, truncated, infos = venv.step([0, 1, 2, 3])  # env 3 autoresets
        assert infos[3]["actions_taken"] == 0


def test_gymnasium_env_checker(server):
    pytest.importorskip("gymnasium")  # optional: runs where gymnasium is importable
    from gymnasium.utils.env_checker import check_env
    with cleanarena.make("paper-env-1", address=server, fidelity="grid") as env:
        check_env(env, skip_render_check=True)
