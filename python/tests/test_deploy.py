"""What deployment needs, tested where no container engine runs (docs/platform.md): the manifest
names the image `scripts/dev image` builds and the ports, flags and probe the server really has;
the Containerfile's install tree (cmake --install, its prefix and data directory) serves from
outside the source tree, with the environment the image sets."""
import os
import pathlib
import re
import shutil
import subprocess
import time

import grpc
import pytest
import yaml

import cleanarena

ROOT = pathlib.Path(__file__).resolve().parents[2]
BINARY = pathlib.Path(os.path.abspath(os.environ.get("CLEANARENA_BIN", str(ROOT / "build" / "bin" / "cleanarena"))))
CONTAINERFILE = (ROOT / "Containerfile").read_text()


def image_tag():
    m = re.search(r"tag=\$\{1:-([^}]+)\}", (ROOT / "scripts" / "dev").read_text())
    assert m, "scripts/dev image has no default tag"
    return m.group(1)


def containerfile_instruction(name):
    m = re.search(rf"^{name} (.+)$", CONTAINERFILE, re.M)
    assert m, f"no {name} in the Containerfile"
    return m.group(1).strip()


def exec_form(value):
    return [s.strip().strip('"') for s in value.strip("[]").split(",")]


def serve_flags():
    out = subprocess.run([str(BINARY), "serve", "--help"], capture_output=True, text=True, check=True).stdout
    return set(re.findall(r"^\s+(--[a-z0-9-]+)", out, re.M))


def health(address):
    """grpc.health.v1.Health/Check with an empty request, raw bytes: the status field (1 = SERVING)."""
    with grpc.insecure_channel(address) as channel:
        reply = channel.unary_unary("/grpc.health.v1.Health/Check")(b"", timeout=10)
    return reply[1] if reply[:1] == b"\x08" else 0  # field 1, varint


@pytest.fixture(scope="module")
def binary():
    if not BINARY.exists():
        pytest.skip(f"no server binary at {BINARY} (scripts/dev build)")
    return BINARY


def test_the_manifest_runs_the_image_with_flags_ports_and_a_probe_the_server_has(binary):
    docs = [d for d in yaml.safe_load_all((ROOT / "deploy" / "cleanarena-serve.yaml").read_text()) if d]
    service = next(d for d in docs if d["kind"] == "Service")
    deployment = next(d for d in docs if d["kind"] == "Deployment")
    container = deployment["spec"]["template"]["spec"]["containers"][0]
    assert container["image"] == image_tag()
    args = container["args"]
    assert args[0] == "serve"
    flags = serve_flags()
    for a in args[1:]:
        if a.startswith("--"):
            assert a in flags, f"the manifest passes {a}, which `cleanarena serve` does not know"
    port = int(args[args.index("--address") + 1].rsplit(":", 1)[1])
    assert container["ports"][0]["containerPort"] == port
    assert container["readinessProbe"]["grpc"]["port"] == port
    assert service["spec"]["ports"][0]["port"] == port
    # the image itself: the same port exposed and served by default
    assert int(containerfile_instruction("EXPOSE")) == port
    cmd = exec_form(containerfile_instruction("CMD"))
    assert cmd[0] == "serve" and cmd[cmd.index("--address") + 1].endswith(f":{port}")
    for a in cmd[1:]:
        if a.startswith("--"):
            assert a in flags, a
    assert re.search(r"^USER (?!0\b|root\b)\S+", CONTAINERFILE, re.M), "the image runs as root"


def test_the_images_install_tree_serves_from_outside_the_source_tree(binary, tmp_path):
    prefix = re.search(r"cmake --install \S+ --prefix (\S+)", CONTAINERFILE).group(1)
    data_dir = containerfile_instruction("ENV").split("=", 1)[1]
    entrypoint = exec_form(containerfile_instruction("ENTRYPOINT"))[0]
    assert data_dir.startswith(prefix + "/") and entrypoint.startswith(prefix + "/")
    # the same install, into a scratch root instead of /
    root = tmp_path / "image"
    build_dir = binary.parent.parent
    subprocess.run(["cmake", "--install", str(build_dir), "--prefix", str(root) + prefix], check=True,
                   capture_output=True)
    installed = pathlib.Path(str(root) + entrypoint)
    data = pathlib.Path(str(root) + data_dir)
    assert installed.is_file() and os.access(installed, os.X_OK)
    shipped = sorted(p.stem for p in (ROOT / "scenarios").glob("*.textproto"))
    assert sorted(p.stem for p in (data / "scenarios").glob("*.textproto")) == shipped
    assert (data / "robots" / "cleanarena_arm.urdf").is_file()
    # served with the image's environment (its data directory), from /
    env = {"PATH": "/usr/bin:/bin", "CLEANARENA_DATA_DIR": str(data)}
    proc = subprocess.Popen([str(installed), "serve", "--address", "127.0.0.1:0"], cwd="/", env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        m = re.search(r"port (\d+)", proc.stdout.readline())
        assert m, "serve did not start"
        address = f"127.0.0.1:{m.group(1)}"
        deadline = time.time() + 10
        while health(address) != 1 and time.time() < deadline:
            time.sleep(0.05)
        assert health(address) == 1, "grpc.health.v1 does not say SERVING"
        with cleanarena.make("paper-env-2", address=address, fidelity="grid") as env_:
            obs, _ = env_.reset(seed=1)
            assert obs["class_probs"].shape[0] == env_.action_space.n - 1
    finally:
        proc.terminate()
        assert proc.wait(timeout=10) == 0
    shutil.rmtree(root)
