"""Builds the cleanarena client package; the gRPC stubs (cleanarena.v1) are generated from the
repository's proto/ at build time (grpc_tools.protoc: Debian's python3-grpc-tools), so the wheel
needs no C++ build. Configuration is in pyproject.toml."""
import os
import pathlib

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = pathlib.Path(__file__).resolve().parent
PROTOS = ("scenario.proto", "env_service.proto", "robot_driver.proto")


def proto_root():
    root = pathlib.Path(os.environ.get("CLEANARENA_PROTO_DIR", HERE.parent / "proto"))
    if not all((root / "cleanarena" / "v1" / p).is_file() for p in PROTOS):
        raise SystemExit(f"cleanarena: the .proto files are not under {root} (set CLEANARENA_PROTO_DIR to the "
                         "repository's proto/ directory)")
    return root


class BuildPyWithStubs(build_py):
    """build_py, then cleanarena/v1/*_pb2*.py generated into the build directory."""

    def run(self):
        super().run()
        from grpc_tools import protoc  # at build time only

        root = proto_root()
        out = pathlib.Path(self.build_lib)
        (out / "cleanarena" / "v1").mkdir(parents=True, exist_ok=True)
        includes = [f"-I{root}"]
        bundled = pathlib.Path(protoc.__file__).parent / "_proto"  # google/protobuf/*.proto, where grpc_tools has them
        if bundled.is_dir():
            includes.append(f"-I{bundled}")
        for name in PROTOS:
            args = ["grpc_tools.protoc", *includes, f"--python_out={out}", f"--grpc_python_out={out}",
                    str(root / "cleanarena" / "v1" / name)]
            if protoc.main(args) != 0:
                raise SystemExit(f"cleanarena: grpc_tools.protoc failed on {name}")
        (out / "cleanarena" / "v1" / "__init__.py").write_text('"""Generated gRPC stubs (cleanarena/v1/*.proto)."""\n')


setup(cmdclass={"build_py": BuildPyWithStubs})
