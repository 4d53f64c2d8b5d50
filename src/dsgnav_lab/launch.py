"""Our `ros2 launch`: start node processes from their entry points, watch them, stop them.

The ROS 2 wheels on PyPI have no `launch`, so `dsgnav run` uses this small process
manager. Each node runs as its own OS process (`python -m PACKAGE.node --ros-args ...`),
in its own session, with the parent-death signal set to SIGTERM, so a launcher killed
by any means leaves no orphans. `check()` raises `NodeDied` naming the first node that
exited, with the node's last error line (each node's output goes to `log_dir/NAME.log`,
or to a temporary directory removed by `stop()`); `stop()` sends SIGINT (a node's quiet
shutdown path), then SIGTERM, then SIGKILL, in the given order, so a recorder can be
stopped last and finish its bag.
"""

from __future__ import annotations

import ctypes
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PR_SET_PDEATHSIG = 1
# a line that says what went wrong: "prog: error: ...", a Python exception, a ROS error log
_ERROR_LINE = re.compile(r"error|exception|traceback|fatal|\[ERROR\]", re.IGNORECASE)
_EXCEPTION_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Interrupt)\b")


def last_error_line(text: str) -> str:
    """The line of a node's output that says why it failed: the last exception line, else
    the last line naming an error, else the last line (a traceback's frames say less)."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for pattern in (_EXCEPTION_LINE, _ERROR_LINE):
        for ln in reversed(lines):
            if pattern.search(ln) and not ln.startswith("Traceback"):
                return ln
    return lines[-1] if lines else ""


class NodeDied(RuntimeError):
    """A node process exited while the launch was running."""

    def __init__(self, name: str, pid: int, returncode: int, tail: str) -> None:
        how = f"signal {-returncode}" if returncode < 0 else f"exit status {returncode}"
        super().__init__(f"{name} (pid {pid}) died ({how})" + (f": {tail}" if tail else ""))
        self.name, self.pid, self.returncode = name, pid, returncode


def die_with_parent() -> None:
    """Runs in the child before exec: SIGTERM when the launcher dies; own process group."""
    os.setsid()
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def _yaml_str(s: str) -> str:
    return "'" + s.replace("'", "''") + "'"


def ros_args(params: dict[str, Any]) -> list[str]:
    """`--ros-args -p name:=value ...` for a dict of ROS parameters (YAML-style values)."""
    out = ["--ros-args"]
    for k, v in params.items():
        if isinstance(v, bool):
            text = "true" if v else "false"
        elif isinstance(v, list | tuple):
            text = "[" + ", ".join(_yaml_str(x) if isinstance(x, str) else str(x) for x in v) + "]"
        elif isinstance(v, float):
            text = repr(v) if v == v else ".nan"
        elif isinstance(v, str):
            text = _yaml_str(v)  # quoted: "" stays a string, "true" / "1.5" are not retyped
        else:
            text = str(v)
        out += ["-p", f"{k}:={text}"]
    return out


@dataclass
class NodeSpec:
    """One process to launch: a name, a module with `main()`, and its ROS parameters."""

    name: str
    module: str
    params: dict[str, Any] = field(default_factory=dict)
    extra_args: list[str] = field(default_factory=list)

    def argv(self) -> list[str]:
        return [sys.executable, "-m", self.module, *self.extra_args, *ros_args(self.params)]


class Launch:
    """A set of running node processes."""

    def __init__(
        self,
        specs: Sequence[NodeSpec],
        log_dir: Path | None = None,
        env: dict[str, str] | None = None,
    ) -> None:
        """`env`: variables set for every node on top of this process's environment (the
        run's ROS_DOMAIN_ID)."""
        self.specs = list(specs)
        self.procs: dict[str, subprocess.Popen] = {}
        self.log_dir = log_dir
        self.env = dict(env or {})
        self.logs: dict[str, Path] = {}
        self._tmp_logs: tempfile.TemporaryDirectory | None = None

    def start(self) -> None:
        from dsgnav.dds import profile_env

        env = profile_env()  # every node with the Fast DDS profile the recorder needs
        env.setdefault("PYTHONUNBUFFERED", "1")
        env.update(self.env)
        log_dir = self.log_dir
        if log_dir is None:  # still kept, so that a node's death can be explained
            self._tmp_logs = tempfile.TemporaryDirectory(prefix="dsgnav-logs-")
            log_dir = Path(self._tmp_logs.name)
        log_dir.mkdir(parents=True, exist_ok=True)
        for spec in self.specs:
            path = log_dir / f"{spec.name}.log"
            self.logs[spec.name] = path
            with path.open("w") as out:
                self.procs[spec.name] = self._popen(spec, out, env)

    def _popen(self, spec: NodeSpec, out: Any, env: dict[str, str]) -> subprocess.Popen:
        return subprocess.Popen(
            spec.argv(),
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            preexec_fn=die_with_parent,
        )

    def pids(self) -> dict[str, int]:
        return {n: p.pid for n, p in self.procs.items()}

    def tail(self, name: str) -> str:
        """The last error line of a node's output ("" if it wrote none)."""
        path = self.logs.get(name)
        if path is None or not path.exists():
            return ""
        return last_error_line(path.read_text(errors="replace"))

    def check(self) -> None:
        """Raise NodeDied if any node has exited."""
        for name, p in self.procs.items():
            rc = p.poll()
            if rc is not None:
                raise NodeDied(name, p.pid, rc, self.tail(name))

    def stop(self, order: Sequence[str] | None = None, grace_s: float = 5.0) -> None:
        """Stop every node: SIGINT, then SIGTERM, then SIGKILL; in `order` if given."""
        names = list(order or self.procs)
        names += [n for n in self.procs if n not in names]
        for name in names:
            p = self.procs.get(name)
            if p is None or p.poll() is not None:
                continue
            for sig, wait in (
                (signal.SIGINT, grace_s),
                (signal.SIGTERM, 3.0),
                (signal.SIGKILL, 3.0),
            ):
                try:
                    p.send_signal(sig)
                except ProcessLookupError:
                    break
                try:
                    p.wait(wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        deadline = time.monotonic() + 5.0
        for p in self.procs.values():
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if self._tmp_logs is not None:
            self._tmp_logs.cleanup()
            self._tmp_logs = None
