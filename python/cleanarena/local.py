"""LocalServer: `cleanarena serve` on a free loopback port, for examples, tests and benchmarks."""
import os
import re
import subprocess


class LocalServer:
    """Starts `cleanarena serve --address 127.0.0.1:0 FLAGS...` and waits for the port it prints.

        with cleanarena.LocalServer() as server:
            env = cleanarena.make("paper-env-1", address=server.address, fidelity="grid")

    binary: the cleanarena executable (default: $CLEANARENA_BIN, else build/bin/cleanarena).
    log: a file object for the server's log (stderr); None discards it. stop() sends SIGTERM
    and returns the exit status (0 after a graceful shutdown)."""

    def __init__(self, *flags, binary=None, log=None):
        binary = binary or os.environ.get("CLEANARENA_BIN", "build/bin/cleanarena")
        self.proc = subprocess.Popen([binary, "serve", "--address", "127.0.0.1:0", *flags], stdout=subprocess.PIPE,
                                     stderr=log if log is not None else subprocess.DEVNULL, text=True)
        line = self.proc.stdout.readline()
        m = re.search(r"port (\d+)", line)
        if not m:
            self.proc.kill()
            self.proc.wait()
            raise RuntimeError(f"{binary} serve did not start: {line!r} (exit status {self.proc.returncode})")
        self.address = f"127.0.0.1:{m.group(1)}"

    def stop(self, timeout=10):
        if self.proc.poll() is None:
            self.proc.terminate()
        return self.proc.wait(timeout=timeout)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False
