"""The client as a training machine gets it: the wheel `scripts/dev wheel` builds, installed into a
fresh virtual environment (Debian's grpcio and numpy through --system-site-packages), imported
from outside the source tree with nothing of the build on the path, and a session run against a
server."""
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BINARY = os.path.abspath(os.environ.get("CLEANARENA_BIN", str(ROOT / "build" / "bin" / "cleanarena")))


# what of the environment a user's shell would not have: the build's stubs and sources
CLEAN_ENV = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CLEANARENA_BIN")}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    # built from a copy, as scripts/dev wheel does: setuptools writes its egg-info beside the
    # sources, and on PYTHONPATH that would read as cleanarena installed
    stage = tmp_path_factory.mktemp("stage")
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(ROOT / "python" / name, stage / name)
    shutil.copytree(ROOT / "python" / "cleanarena", stage / "cleanarena", ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--wheel-dir", str(out),
                    str(stage)], check=True, capture_output=True, env={**CLEAN_ENV, "CLEANARENA_PROTO_DIR": str(ROOT / "proto")})
    wheels = list(out.glob("cleanarena-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_the_wheel_is_pure_python_with_the_stubs_and_three_dependencies(wheel):
    assert wheel.name.endswith("-py3-none-any.whl"), wheel.name
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
        requires = sorted(line.split(":", 1)[1].strip() for line in z.read(meta).decode().splitlines()
                          if line.startswith("Requires-Dist:") and "extra ==" not in line)
    for module in ("cleanarena/__init__.py", "cleanarena/client.py", "cleanarena/local.py",
                   "cleanarena/v1/env_service_pb2.py", "cleanarena/v1/env_service_pb2_grpc.py",
                   "cleanarena/v1/scenario_pb2.py"):
        assert module in names, f"{module} not in the wheel: {names}"
    assert not [n for n in names if n.endswith((".so", ".pyd", ".dll"))], "a compiled file in a pure-Python wheel"
    assert requires == ["grpcio", "numpy", "protobuf"], requires


def test_installed_outside_the_tree_it_runs_a_session(wheel, tmp_path):
    if not os.path.exists(BINARY):
        pytest.skip(f"no server binary at {BINARY} (scripts/dev build)")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, capture_output=True)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", str(wheel)], check=True,
                   capture_output=True, env=CLEAN_ENV)
    script = textwrap.dedent(f"""
        import cleanarena, numpy
        assert cleanarena.__file__.startswith({str(venv)!r}), cleanarena.__file__
        with cleanarena.LocalServer(binary={BINARY!r}) as server:
            with cleanarena.make("paper-env-1", address=server.address, fidelity="grid") as env:
                obs, info = env.reset(seed=3)
                assert obs["class_probs"].dtype == numpy.float32 and obs["class_probs"].ndim == 2
                obs, reward, terminated, truncated, info = env.step(env.action_space.n - 1)  # STOP
                assert terminated and not truncated
        print("ran")
    """)
    done = subprocess.run([str(python), "-c", script], cwd=tmp_path, env=CLEAN_ENV, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip() == "ran"
