"""The Python client against a real `cleanarena serve` started by the test."""
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import grpc
import numpy as np
import pytest

import cleanarena


BINARY = os.environ.get("CLEANARENA_BIN", "build/bin/cleanarena")


def serve(*flags, idle_timeout_s=60):
    """A LocalServer with its log (stderr) in a file, server.log; returns (server, address)."""
    log = tempfile.NamedTemporaryFile("w+", prefix="cleanarena-serve-", suffix=".log")
    server = cleanarena.LocalServer("--idle-timeout-s", str(idle_timeout_s), *flags, binary=BINARY, log=log)
    server.log = log
    return server, server.address


def server_log(server):
    with open(server.log.name) as f:
        return f.read()


def stop(server):
    assert server.stop() == 0, "graceful shutdown on SIGTERM"


@pytest.fixture(scope="module")
def server():
    proc, address = serve()
    yield address
    stop(proc)


def test_episode_to_the_end_and_close(server):
    with cleanarena.make("paper-env-1", address=server, fidelity="grid") as env:
        obs, info = env.reset(seed=3)
        n = env.action_space.n - 1
        assert obs["class_probs"].shape == (n, 3) and obs["class_probs"].dtype == np.float32
        assert np.allclose(obs["class_probs"].sum(axis=1), 1.0, atol=1e-5)
        assert info["action_mask"].shape == (n + 1,)
        assert env.observation_space["class_probs"].contains(obs["class_probs"])
        spec = env.spec_proto
        alpha, cols, size = spec.reward_alpha, spec.cols, spec.cell_size_m
        assert 0 <= alpha <= 1 and spec.distance_metric == "euclidean"
        total, expected_total, tool = 0.0, 0.0, int(obs["tool_cell"])
        for cell in range(10):
            obs, reward, terminated, truncated, info = env.step(cell)
            total += reward
            assert not terminated and not truncated
            assert info["cell_transitions"].shape == (3, 3)
            # travel: the Euclidean distance between the cells' centres, metres
            dr, dc = cell // cols - tool // cols, cell % cols - tool % cols
            assert info["travel_m"] == pytest.approx(size * np.hypot(dr, dc), abs=1e-12)
            # the change paid for is the acted cell's observed one: 1 - diagonal / all
            t = info["cell_transitions"]
            if t.sum() > 0:
                assert info["changed_fraction"] == pytest.approx(1 - np.trace(t) / t.sum(), abs=1e-12)
            assert reward == pytest.approx(alpha * info["changed_fraction"] - (1 - alpha) * info["travel_m"], abs=1e-12)
            expected_total += alpha * info["changed_fraction"] - (1 - alpha) * info["travel_m"]
            tool = int(obs["tool_cell"])
            assert tool == cell
        assert total == pytest.approx(expected_total, abs=1e-9)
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


def test_a_familys_scenario_is_drawn_on_the_server(server):
    # (family, seed): the scenario of that seed, the same one every time; the grid is the
    # drawn table's (as many whole cells as fit), and a seed outside both splits is refused
    # naming the field
    def first_steps(scenario):
        with cleanarena.make(scenario, address=server, fidelity="grid") as env:
            obs, _ = env.reset(seed=2)
            return env.spec_proto.rows, env.spec_proto.cols, obs["class_probs"].copy(), [env.step(a)[1] for a in (3, 4, 5)]
    rows, cols, probs, rewards = first_steps(("paper-tables", 801))
    again = first_steps(("paper-tables", 801))
    assert (rows, cols) == again[:2] and np.array_equal(probs, again[2]) and rewards == again[3]
    assert 14 <= rows <= 18 and 9 <= cols <= 12
    other = first_steps(("paper-tables", 802))
    assert (other[0], other[1]) != (rows, cols) or not np.array_equal(other[2], probs)
    with pytest.raises(grpc.RpcError) as e:
        cleanarena.make(("paper-tables", 1000), address=server, fidelity="grid")
    assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "family_scenario.seed = 1000: must be in [0, 1000)" in e.value.details()
    with pytest.raises(grpc.RpcError) as e:
        cleanarena.make(("../scenarios/paper-env-1", 1), address=server, fidelity="grid")
    assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "must be a shipped family: paper-tables" in e.value.details()
    with pytest.raises(ValueError):
        cleanarena.make(("paper-tables", -1), address=server, fidelity="grid")


def test_vector_session(server):
    with cleanarena.make("paper-env-1", address=server, fidelity="grid", num_envs=4, autoreset="next_step") as venv:
        obs, infos = venv.reset(seed=0)
        assert obs["class_probs"].shape == (4, 135, 3)
        assert venv.observation_space["class_probs"].shape == (4, 135, 3)
        assert venv.observation_space["class_probs"].contains(obs["class_probs"])
        assert venv.single_observation_space["observed"].shape == (135,)
        assert venv.action_space.contains(np.array([0, 1, 135, 3]))
        assert not venv.action_space.contains(np.array([0, 1, 136, 3]))
        assert str(getattr(venv.metadata["autoreset_mode"], "value", venv.metadata["autoreset_mode"])) == "NextStep"
        obs, rewards, terminated, truncated, infos = venv.step([0, 1, 2, 135])
        assert rewards.shape == (4,) and terminated[3] and not terminated[0]
        obs, rewards, terminated, truncated, infos = venv.step([0, 1, 2, 3])  # env 3 autoresets
        assert infos["actions_taken"].tolist() == [2, 2, 2, 0]
        assert infos["reset"].tolist() == [False, False, False, True]
        assert obs["tool_cell"].tolist() == [0, 1, 2, 0]
        with pytest.raises(ValueError):
            venv.step([0, 1])


def test_vector_session_over_a_stream_steps_as_the_unary_one(server):
    def run(stream):
        with cleanarena.make("paper-env-2", address=server, fidelity="grid", num_envs=3, autoreset="same_step",
                             seed=5, stream=stream) as venv:
            venv.reset()
            rewards = [venv.step([a, a + 1, 135])[1] for a in range(0, 40, 4)]
            if stream:
                with pytest.raises(grpc.RpcError) as e:
                    venv.step([0, 1, 999])
                assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT and "actions[2] = 999" in e.value.details()
                venv.step([1, 2, 3])  # the session lives on; a new stream carries on
            return np.array(rewards)
    assert np.array_equal(run(False), run(True))


def test_physics_env_renders_its_camera_frame(server):
    with cleanarena.make("paper-env-1", address=server, fidelity="physics", render_mode="rgb_array") as env:
        obs, info = env.reset(seed=1)
        frame = env.render()
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 100  # a picture, not a blank
        env.step(60)
        assert not np.array_equal(env.render(), frame)  # the arm moved, the beans went
    with pytest.raises(grpc.RpcError) as e:
        cleanarena.make("paper-env-1", address=server, fidelity="grid", render_mode="rgb_array")
    assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    with pytest.raises(ValueError):
        cleanarena.make("paper-env-1", address=server, render_mode="human")


def test_tls(tmp_path):
    for name in ("a", "b"):
        subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                        "-nodes", "-days", "2", "-subj", "/CN=localhost",
                        "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1",
                        "-keyout", str(tmp_path / f"{name}.key"), "-out", str(tmp_path / f"{name}.crt")],
                       check=True, capture_output=True)
    proc, address = serve("--tls-cert", str(tmp_path / "a.crt"), "--tls-key", str(tmp_path / "a.key"))
    try:
        ca = (tmp_path / "a.crt").read_bytes()
        with cleanarena.make("paper-env-1", address=address, fidelity="grid", root_certificates=ca) as env:
            env.reset(seed=0)
            env.step(3)
        with pytest.raises(grpc.RpcError):  # a plaintext client gets nowhere
            cleanarena.make("paper-env-1", address=address, fidelity="grid", timeout=5)
        with pytest.raises(grpc.RpcError):  # nor one that trusts another CA
            cleanarena.make("paper-env-1", address=address, fidelity="grid", timeout=5,
                            root_certificates=(tmp_path / "b.crt").read_bytes())
    finally:
        stop(proc)
    # mutual TLS: only clients with a certificate signed by the client CA (b's) get in
    proc, address = serve("--tls-cert", str(tmp_path / "a.crt"), "--tls-key", str(tmp_path / "a.key"),
                          "--tls-client-ca", str(tmp_path / "b.crt"))
    try:
        with cleanarena.make("paper-env-1", address=address, fidelity="grid", root_certificates=ca,
                             certificate_chain=(tmp_path / "b.crt").read_bytes(),
                             private_key=(tmp_path / "b.key").read_bytes()) as env:
            env.reset(seed=0)
        with pytest.raises(grpc.RpcError):
            cleanarena.make("paper-env-1", address=address, fidelity="grid", timeout=5, root_certificates=ca)
    finally:
        stop(proc)
    bad = subprocess.run([BINARY, "serve", "--tls-cert", str(tmp_path / "a.crt")], capture_output=True, text=True)
    assert bad.returncode == 2 and "--tls-cert and --tls-key: give both or neither" in bad.stderr


def _reflection_services(address):
    """The services a server lists over grpc.reflection.v1alpha, speaking its protobuf by hand
    (Debian has no grpcio-reflection): ServerReflectionRequest{list_services: ""} is 3a 00."""
    with grpc.insecure_channel(address) as channel:
        call = channel.stream_stream("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo")
        replies = list(call(iter([b"\x3a\x00"]), timeout=5))
    return replies[0]


def test_reflection_only_behind_its_flag(server):
    with pytest.raises(grpc.RpcError) as e:
        _reflection_services(server)
    assert e.value.code() == grpc.StatusCode.UNIMPLEMENTED
    proc, address = serve("--reflection")
    try:
        listing = _reflection_services(address)
        assert b"cleanarena.v1.EnvService" in listing and b"grpc.health.v1.Health" in listing
    finally:
        stop(proc)


def test_example_policy_learns_to_beat_random(server):
    """python/examples/train_policy.py, shortened: the trained policy beats the random one on
    held-out seeds, in return and in dirt left (the dirt is the evaluation's ground truth)."""
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).parents[1] / "examples" / "train_policy.py"
    spec = importlib.util.spec_from_file_location("train_policy", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    results = example.run(server, iterations=60, num_envs=16, eval_seeds=range(2000, 2004), max_actions=60, log=None)
    assert results["trained"][0] > results["random"][0] + 0.5
    assert results["trained"][1] < results["random"][1]


def test_a_killed_client_is_reaped():
    proc, address = serve(idle_timeout_s=1)
    try:
        client = ("import os, signal, cleanarena\n"
                  f"env = cleanarena.make('paper-env-1', address='{address}', fidelity='grid')\n"
                  "env.reset(seed=0); env.step(3)\n"
                  "os.kill(os.getpid(), signal.SIGKILL)\n")
        killed = subprocess.run([sys.executable, "-c", client], env=dict(os.environ))
        assert killed.returncode == -9
        assert "created" in server_log(proc)
        deadline = time.time() + 10
        while "reaped" not in server_log(proc) and time.time() < deadline:
            time.sleep(0.2)
        assert re.search(r"session \w+: reaped, idle longer than 1 s", server_log(proc)), server_log(proc)
        with cleanarena.make("paper-env-1", address=address, fidelity="grid") as env:  # still serving
            env.reset(seed=0)
    finally:
        stop(proc)


def test_tournament_spreads_sessions_over_two_servers(tmp_path):
    """`cleanarena tournament --remote a,b`: gRPC's round_robin spreads the sessions over both
    real servers, and the results are those of the same tournament run locally."""
    (a, a_address), (b, b_address) = serve(), serve()
    try:
        def tournament(out, *remote):
            subprocess.run([BINARY, "tournament", "--fidelity", "grid", "--agents", "transition-learner,random",
                            "--seeds", "3", "--threads", "4", "--out", str(out), *remote],
                           check=True, capture_output=True, text=True)
            with open(out / "episodes.jsonl") as f:
                episodes = [json.loads(line) for line in f]
            for e in episodes:
                e.pop("class_colors", None)  # for pictures: a remote env has none
                e.pop("true_transition_counts", None)  # privileged per-pixel truth: EnvService carries none
            return sorted(episodes, key=lambda e: (e["agent"], e["seed"]))
        remote = tournament(tmp_path / "remote", "--remote", f"{a_address},{b_address}")
        local = tournament(tmp_path / "local")
        assert len(remote) == 6 and remote == local
        for p in (a, b):
            assert server_log(p).count(": created for") >= 1, server_log(p)
    finally:
        stop(a)
        stop(b)


def test_a_remote_tournament_takes_a_compact_encoding(server, tmp_path):
    """`tournament --remote A --probs-encoding uint8`: the sessions ask for it (the server's log
    says nothing else differs), and an agent that reads no class_probs (random) plays the same
    episodes as locally: rewards and dirt come from counts and truth, not from the rounded rows."""
    def tournament(out, *extra):
        subprocess.run([BINARY, "tournament", "--fidelity", "grid", "--agents", "random", "--seeds", "2",
                        "--out", str(out), *extra], check=True, capture_output=True, text=True)
        with open(out / "episodes.jsonl") as f:
            episodes = [json.loads(line) for line in f]
        for e in episodes:
            for key in ("class_colors", "true_transition_counts"):
                e.pop(key, None)
        return sorted(episodes, key=lambda e: e["seed"])
    remote = tournament(tmp_path / "remote", "--remote", server, "--probs-encoding", "uint8")
    assert len(remote) == 2 and remote == tournament(tmp_path / "local")


def test_compact_encodings_give_the_float32_observation_within_their_rounding(server):
    """probs_encoding="float16" / "uint8": float32 arrays, within 2^-12 / 1/255 of the float32
    session's, uint8 rows summing to 1; a vector session of 64 decodes the same way."""
    def first(encoding, num_envs=1):
        with cleanarena.make("paper-env-2", address=server, fidelity="grid", seed=4, num_envs=num_envs,
                             probs_encoding=encoding) as env:
            obs, _ = env.reset(seed=4)
            return obs["class_probs"]
    want = first("float32")
    half, fixed = first("float16"), first("uint8")
    assert half.dtype == fixed.dtype == np.float32 and half.shape == fixed.shape == want.shape
    assert np.max(np.abs(half - want)) <= 2.0 ** -12
    assert np.max(np.abs(fixed - want)) < 1 / 255 + 1e-6
    assert np.allclose(fixed.sum(axis=-1), 1.0, atol=1e-6)
    many = first("uint8", num_envs=64)
    assert many.shape[0] == 64 and np.allclose(many.sum(axis=-1), 1.0, atol=1e-6)
    with pytest.raises(ValueError, match="probs_encoding"):
        cleanarena.make("paper-env-2", address=server, fidelity="grid", probs_encoding="int4")
