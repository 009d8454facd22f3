"""Recordings (docs/recording.md) as another tool reads them: h5py loads a recorded GridEnv
tournament in robomimic's layout, and the transition model fitted offline from a demo's
cell transitions is the matrix the learner reported for that episode."""
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")

ROOT = pathlib.Path(__file__).resolve().parents[2]
BINARY = pathlib.Path(os.path.abspath(os.environ.get("CLEANARENA_BIN", str(ROOT / "build" / "bin" / "cleanarena"))))
sys.path.insert(0, str(ROOT / "python" / "examples"))
import load_dataset  # noqa: E402


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    out, rec = tmp / "out", tmp / "rec"
    subprocess.run([str(BINARY), "tournament", "--fidelity", "grid", "--scenarios", "paper-env-1", "--agents",
                    "transition-learner,random", "--seeds", "3", "--seed-base", "8", "--max-actions", "30",
                    "--out", str(out), "--record", str(rec)], check=True, capture_output=True)
    return out, rec


def test_the_dataset_has_robomimics_layout(recorded):
    out, rec = recorded
    with h5py.File(rec / "dataset.hdf5", "r") as f:
        data = f["data"]
        env_args = json.loads(data.attrs["env_args"])
        assert env_args["env_name"] == "paper-env-1"
        assert env_args["env_kwargs"]["fidelity"] == "grid"
        assert "scenario_textproto" in env_args["env_kwargs"]
        names = sorted(data.keys())
        assert len(names) == 6
        total = 0
        for name in names:
            g = data[name]
            T = int(g.attrs["num_samples"])
            total += T
            assert g["actions"].shape == (T, 1)
            for key in ("rewards", "dones", "states", "next_states"):
                assert g[key].shape == (T,), key
            assert g["dones"][-1] == 1 and not g["dones"][:-1].any()
            assert g["obs/class_probs"].shape == (T, 135, 3)
            np.testing.assert_array_equal(g["obs/class_probs"][1:], g["next_obs/class_probs"][:-1])
            np.testing.assert_allclose(g["obs/class_probs"][()].sum(axis=2), 1.0, atol=1e-5)
            assert g["info/cell_transitions"].shape == (T, 3, 3)
        assert data.attrs["total"] == total
        train = {x.decode() for x in f["mask/train"][()]}
        valid = {x.decode() for x in f["mask/valid"][()]}
        assert train | valid == set(names) and not train & valid
        assert {int(data[n].attrs["seed"]) for n in valid} == {9}, "seed 9 of 8..10 is the valid split"


def test_the_model_fitted_offline_is_the_learners(recorded):
    out, rec = recorded
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    learned = {e["seed"]: np.array(e["learned_transition"]).reshape(3, 3) for e in episodes if e["agent"] == "transition-learner"}
    _, demos, _ = load_dataset.load(rec / "dataset.hdf5")
    fitted = {int(d["attrs"]["seed"]): load_dataset.fit_transition([d]) for d in demos if d["attrs"]["agent"] == "transition-learner"}
    assert fitted.keys() == learned.keys() == {8, 9, 10}
    for seed in learned:
        np.testing.assert_allclose(fitted[seed], learned[seed], rtol=1e-12, atol=1e-12)
    # and the actions are the ones episodes.jsonl lists
    by_seed = {(e["agent"], e["seed"]): e["actions"] for e in episodes}
    for d in demos:
        assert d["actions"][:, 0].tolist() == by_seed[(d["attrs"]["agent"], int(d["attrs"]["seed"]))]


def test_the_example_runs(recorded):
    _, rec = recorded
    r = subprocess.run([sys.executable, str(ROOT / "python" / "examples" / "load_dataset.py"), str(rec / "dataset.hdf5"),
                        "--agent", "transition-learner"], check=True, capture_output=True, text=True)
    assert "P(j | i) fitted offline" in r.stdout and "3 picked" in r.stdout


def test_replay_is_bit_equal_and_names_a_changed_action(recorded, tmp_path):
    _, rec = recorded
    r = subprocess.run([str(BINARY), "replay", str(rec / "dataset.hdf5")], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("bit-equal") == 6
    # one action changed in a copy: the replay diverges at that step
    edited = tmp_path / "edited.hdf5"
    edited.write_bytes((rec / "dataset.hdf5").read_bytes())
    with h5py.File(edited, "r+") as f:
        actions = f["data/demo_0/actions"]
        a = actions[()]
        mask = f["data/demo_0/obs/action_mask"][2]
        a[2, 0] = next(c for c in range(135) if mask[c] and c != a[2, 0])
        actions[...] = a
    r = subprocess.run([str(BINARY), "replay", str(edited), "--episode", "0"], capture_output=True, text=True)
    assert r.returncode == 1
    assert "differs at step 3" in r.stdout, r.stdout


def test_a_session_recorded_by_the_server(tmp_path):
    """make(record=True) against `serve --record-dir`: the session's episodes land in its own
    directory on the server, in the same layout, and replay bit-equal; a server without the
    flag refuses the request."""
    import grpc

    import cleanarena
    server = cleanarena.LocalServer("--record-dir", str(tmp_path), binary=str(BINARY))
    try:
        with cleanarena.make("paper-env-1", address=server.address, fidelity="grid", record=True) as env:
            env.reset(seed=5)
            for cell in (3, 4, 5):
                env.step(cell)
            *_, terminated, _, _ = env.step(env.action_space.n - 1)
            assert terminated
    finally:
        assert server.stop() == 0
    datasets = list(tmp_path.glob("*/dataset.hdf5"))
    assert len(datasets) == 1, list(tmp_path.rglob("*"))
    with h5py.File(datasets[0], "r") as f:
        demo = f["data/demo_0"]
        assert demo["actions"][:, 0].tolist() == [3, 4, 5, 135]
        assert int(demo.attrs["seed"]) == 5
    r = subprocess.run([str(BINARY), "replay", str(datasets[0])], capture_output=True, text=True)
    assert r.returncode == 0 and "bit-equal, 4 steps" in r.stdout, r.stdout + r.stderr
    plain = cleanarena.LocalServer(binary=str(BINARY))
    try:
        with pytest.raises(grpc.RpcError) as e:
            cleanarena.make("paper-env-1", address=plain.address, fidelity="grid", record=True)
        assert e.value.code() == grpc.StatusCode.FAILED_PRECONDITION and "--record-dir" in e.value.details()
    finally:
        plain.stop()


def test_replay_of_a_corrupted_file_fails_cleanly(recorded, tmp_path):
    """Bytes of an episode file changed at random: replay answers 0 (bytes it does not read), 1
    (a difference) or 2 (a clear error), never a crash or a hang, and prints only ASCII (a
    corrupted name or value is escaped)."""
    import random
    _, rec = recorded
    data = next((rec / "episodes").glob("*.hdf5")).read_bytes()
    rng = random.Random(7)
    seen = set()
    for trial in range(40):
        b = bytearray(data)
        for _ in range(4):
            b[rng.randrange(len(b))] = rng.randrange(256)
        path = tmp_path / f"mutated_{trial}.hdf5"
        path.write_bytes(bytes(b))
        r = subprocess.run([str(BINARY), "replay", str(path)], capture_output=True, timeout=60)
        assert r.returncode in (0, 1, 2), (trial, r.returncode, r.stderr[-300:])
        (r.stdout + r.stderr).decode("ascii")
        seen.add(r.returncode)
    assert 2 in seen, "some corruption is caught by the reader"
