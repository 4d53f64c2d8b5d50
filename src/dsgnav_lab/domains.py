"""ROS domains for `dsgnav run`: one simulator-driven run per domain on a machine.

Two node graphs in one DDS domain see each other's topics: the second run's
`reset_episode` reaches the first run's simulator, statuses of both runs mix and one of
them stalls. A simulator-driven run therefore takes a domain of its own, held by an
exclusive `fcntl.flock` on `<runtime dir>/domain-<N>.lock` for the run's life (the kernel
drops the lock when the launcher exits, however it exits, so a killed run never leaves a
domain taken). Free domains are tried from the top of the portable range (101) down, past
the environment's `ROS_DOMAIN_ID` (a user's own nodes, Hydra, a test's peers live there)
and 0 (the default every unconfigured ROS program uses).

Real DSG sources (`hydra`, `file:`), `dsgnav replay` and the node entry points stay on the
environment's domain, since they must meet nodes that dsgnav did not start; `--domain-id N`
chooses the domain of any of them explicitly.
"""

from __future__ import annotations

import fcntl
import os
from dataclasses import dataclass
from pathlib import Path

from dsgnav.rosnode import DOMAIN_ENV, MAX_DOMAIN_ID, check_domain_id

AUTO_POOL = tuple(range(101, 0, -1))  # portable domain ids (UDP ports below the ephemeral range)


class DomainBusy(RuntimeError):
    """No domain could be taken (every one of the pool, or the one asked for, is held)."""


def runtime_dir() -> Path:
    """A per-user directory for the lock files (`$XDG_RUNTIME_DIR/dsgnav`, else /tmp)."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    root = Path(base) / "dsgnav" if base else Path(f"/tmp/dsgnav-{os.getuid()}")
    root.mkdir(mode=0o700, parents=True, exist_ok=True)
    return root


def environment_domain() -> int:
    """The environment's ROS_DOMAIN_ID (0 when unset, as rclpy reads it)."""
    text = os.environ.get(DOMAIN_ENV, "").strip()
    try:
        return check_domain_id(int(text)) if text else 0
    except ValueError:
        return 0


@dataclass
class DomainLock:
    """A held domain: `domain_id`, released by `release()` or when the process exits."""

    domain_id: int
    fd: int

    def release(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = -1

    def __enter__(self) -> DomainLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _try_lock(domain_id: int) -> DomainLock | None:
    path = runtime_dir() / f"domain-{domain_id}.lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return DomainLock(domain_id, fd)


def holder(domain_id: int) -> str:
    """Who holds a domain's lock, for a message (`pid N`, or `another run`)."""
    try:
        pid = (runtime_dir() / f"domain-{domain_id}.lock").read_text().strip()
    except OSError:
        pid = ""
    return f"pid {pid}" if pid.isdigit() else "another run"


def acquire_domain(domain_id: int | None = None) -> DomainLock:
    """Take `domain_id`, or the first free domain of the pool; DomainBusy if none."""
    if domain_id is not None:
        check_domain_id(domain_id)
        lock = _try_lock(domain_id)
        if lock is None:
            raise DomainBusy(
                f"ROS domain {domain_id} is held by another dsgnav run ({holder(domain_id)})"
            )
        return lock
    skip = {0, environment_domain()}
    for d in AUTO_POOL:
        if d in skip:
            continue
        lock = _try_lock(d)
        if lock is not None:
            return lock
    raise DomainBusy(
        f"every ROS domain 1..{AUTO_POOL[0]} is held by a dsgnav run; give --domain-id "
        f"(0..{MAX_DOMAIN_ID}) or wait"
    )


__all__ = ["AUTO_POOL", "DomainBusy", "DomainLock", "acquire_domain", "environment_domain"]
