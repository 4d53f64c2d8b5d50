"""Run dsgnav's own node entry points as real processes in tests (always killed after)."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import tempfile
from collections.abc import Iterator


@contextlib.contextmanager
def node_process(module: str, *params: str, limit_s: float = 60.0) -> Iterator[subprocess.Popen]:
    """`python -m MODULE --ros-args -p P ...` under `timeout`, its output kept in a file
    (`proc.log()` reads it, for failure messages); terminated when the block ends."""
    args = [a for p in params for a in ("-p", p)]
    log = tempfile.TemporaryFile(mode="w+")
    cmd = ["timeout", "-k", "3", str(limit_s), sys.executable, "-m", module, "--ros-args", *args]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)

    def read_log() -> str:
        log.flush()
        log.seek(0)
        return log.read()

    proc.log = read_log
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def run_node(module: str, *params: str, limit_s: float = 20.0) -> subprocess.CompletedProcess:
    """Run a node to its exit (for start-up errors): return code and output."""
    args = [a for p in params for a in ("-p", p)]
    return subprocess.run(
        ["timeout", "-k", "3", str(limit_s), sys.executable, "-m", module, "--ros-args", *args],
        capture_output=True,
        text=True,
    )
