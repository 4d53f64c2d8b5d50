"""Where a node's lockstep step goes: `dsgnav bench loop`'s per-role breakdown.

Off unless the environment names a folder in `DSGNAV_STEP_TIMES` (the bench sets it for
the processes it launches); then a node process

- times named phases of its callbacks in main-thread CPU (`phase("publish")`, ...);
- calls `step()` when it has handled one lockstep step: the totals are kept from the
  first step to the last only (start-up and the idle tail after the run stay out);
- at shutdown `dump(role)` writes `DIR/ROLE.json`: per phase its total, `other` (the
  main thread's CPU outside the phases: the executor, taking and deserialising messages,
  callback glue), `wait` (wall minus main-thread CPU: blocked on the others, or on a core),
  `process_cpu` (every thread: DDS, a writer thread) and the step count;
- counts its transport: every publish of a publisher wrapped by `counted_publisher` and
  every message handed to a callback wrapped by `counted_callback` (the nodes' and the
  relay's own), per topic its calls, how many of them were CDR bytes (a raw publish or a
  raw subscription's take) and those bytes; `dump` writes them too (`traffic`, over the
  process's whole life: both sides of the bench run the same episodes, so totals compare).

With `DSGNAV_PROFILE` naming a folder too, the main thread also runs under cProfile from
the first step on (timed in main-thread CPU), and `dump(role)` writes `DIR/ROLE.prof`
(pstats): where `other` goes,
function by function (the timings then include the profiler's own overhead).

Main-thread CPU (`time.thread_time_ns`) rather than wall time inside the phases, so that
the parts add up to the wall time exactly even on a loaded machine (being preempted
counts as waiting). Disabled, `phase` is a shared no-op context, `step` returns at
once and the two wrappers hand back what they were given (the publisher itself, the
callback itself), so nodes keep the calls in their hot paths. Nothing here imports rclpy.
"""

from __future__ import annotations

import json
import os
import time
from collections import defaultdict
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any, TypeVar

ENV = "DSGNAV_STEP_TIMES"
PROFILE_ENV = "DSGNAV_PROFILE"
_NULL = nullcontext()
TRANSPORT = ("publish", "take")  # the two kinds of traffic counted
_F = TypeVar("_F", bound=Callable[..., Any])
_P = TypeVar("_P")


class _Phase(AbstractContextManager):
    """Adds the main-thread CPU of its body to one phase's pending total."""

    __slots__ = ("times", "name", "t0")

    def __init__(self, times: StepTimes, name: str) -> None:
        self.times, self.name, self.t0 = times, name, 0

    def __enter__(self) -> _Phase:
        self.t0 = time.thread_time_ns()
        return self

    def __exit__(self, *exc: object) -> None:
        self.times.pending[self.name] += time.thread_time_ns() - self.t0


class _CountedPublisher:
    """A publisher whose `publish` counts the message first; everything else is the
    publisher's."""

    __slots__ = ("_pub", "_topic", "_times")

    def __init__(self, pub: Any, times: StepTimes) -> None:
        self._pub, self._times = pub, times
        self._topic = str(pub.topic_name).lstrip("/")

    def publish(self, msg: Any) -> None:
        self._times.count("publish", self._topic, msg)
        self._pub.publish(msg)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._pub, name)


class StepTimes:
    """Per-phase totals of one process, committed at each `step()`."""

    def __init__(self, out_dir: str | None, profile_dir: str | None = None) -> None:
        self.out_dir = Path(out_dir) if out_dir else None
        self.profile_dir = Path(profile_dir) if profile_dir and out_dir else None
        self.profiler: Any = None
        self.pending: dict[str, int] = defaultdict(int)
        self.totals: dict[str, int] = defaultdict(int)
        self.steps = 0
        # (kind, topic) -> [calls, calls with CDR bytes, their bytes]
        self.traffic: dict[tuple[str, str], list[int]] = {}
        self.first: tuple[int, int, int] | None = None  # (wall, thread cpu, process cpu)
        self.last: tuple[int, int, int] | None = None

    @property
    def enabled(self) -> bool:
        return self.out_dir is not None

    def phase(self, name: str) -> AbstractContextManager:
        """A context timing its body as phase `name` (a no-op when disabled)."""
        return _Phase(self, name) if self.out_dir is not None else _NULL

    def count(self, kind: str, topic: str, msg: Any) -> None:
        """One `kind` ("publish" or "take") of `msg` on `topic`: CDR bytes (a raw publish
        or take) are counted with their length, a message object as a call only."""
        if self.out_dir is None:
            return
        c = self.traffic.get((kind, topic))
        if c is None:
            c = self.traffic[(kind, topic)] = [0, 0, 0]
        c[0] += 1
        if isinstance(msg, bytes | bytearray):
            c[1] += 1
            c[2] += len(msg)

    def counted_publisher(self, pub: _P) -> _P:
        """`pub`, with every `publish` counted (`pub` itself when disabled)."""
        if self.out_dir is None:
            return pub
        return _CountedPublisher(pub, self)  # type: ignore[return-value]

    def counted_callback(self, topic: str, callback: _F) -> _F:
        """A subscription callback that counts each message it is handed as one take on
        `topic` (`callback` itself when disabled). It takes the message only, as rclpy
        sees from its signature."""
        if self.out_dir is None:
            return callback
        name, count = topic.lstrip("/"), self.count

        def counted(msg: Any) -> Any:
            count("take", name, msg)
            return callback(msg)

        return counted  # type: ignore[return-value]

    def traffic_summary(self) -> dict[str, dict[str, dict[str, int]]]:
        """The counts by kind, then topic: `calls`, `raw` (those with CDR bytes), `bytes`."""
        out: dict[str, dict[str, dict[str, int]]] = {}
        for (kind, topic), (calls, raw, nbytes) in sorted(self.traffic.items()):
            out.setdefault(kind, {})[topic] = {"calls": calls, "raw": raw, "bytes": nbytes}
        return out

    def step(self) -> None:
        """One lockstep step handled: commit what was timed since the previous one."""
        if self.out_dir is None:
            return
        now = (time.perf_counter_ns(), time.thread_time_ns(), time.process_time_ns())
        if self.first is None:
            self.first = now  # the window opens here: what came before is start-up
            if self.profile_dir is not None:
                import cProfile

                self.profiler = cProfile.Profile(time.thread_time)  # CPU, not waits
                self.profiler.enable()
        else:
            self.steps += 1
            for k, v in self.pending.items():
                self.totals[k] += v
        self.pending.clear()
        self.last = now

    def summary(self) -> dict[str, Any]:
        """Totals in ms over the window and per step (what `dump` writes)."""
        out: dict[str, Any] = {"steps": self.steps}
        if self.traffic:
            out["traffic"] = self.traffic_summary()
        if self.first is None or self.last is None or self.steps == 0:
            return out
        wall, cpu, proc = (b - a for a, b in zip(self.first, self.last, strict=True))
        phases = dict(self.totals)
        phases["other"] = max(0, cpu - sum(self.totals.values()))
        phases["wait"] = max(0, wall - cpu)
        out["wall_ms"] = wall / 1e6
        out["process_cpu_ms"] = proc / 1e6
        out["phases_ms"] = {k: v / 1e6 for k, v in phases.items()}
        return out

    def dump(self, role: str) -> None:
        """Write DIR/ROLE.json (nothing when disabled)."""
        if self.out_dir is None:
            return
        self.out_dir.mkdir(parents=True, exist_ok=True)
        (self.out_dir / f"{role}.json").write_text(json.dumps(self.summary()))
        if self.profiler is not None and self.profile_dir is not None:
            self.profiler.disable()
            self.profile_dir.mkdir(parents=True, exist_ok=True)
            self.profiler.dump_stats(str(self.profile_dir / f"{role}.prof"))


TIMES = StepTimes(os.environ.get(ENV) or None, os.environ.get(PROFILE_ENV) or None)
"""This process's timer, from the environment at import."""


def phase(name: str) -> AbstractContextManager:
    """`TIMES.phase(name)`."""
    return TIMES.phase(name)


def step() -> None:
    """`TIMES.step()`."""
    TIMES.step()


def dump(role: str) -> None:
    """`TIMES.dump(role)`."""
    TIMES.dump(role)


def counted_publisher(pub: _P) -> _P:
    """`TIMES.counted_publisher(pub)`."""
    return TIMES.counted_publisher(pub)


def counted_callback(topic: str, callback: _F) -> _F:
    """`TIMES.counted_callback(topic, callback)`."""
    return TIMES.counted_callback(topic, callback)


def read_breakdown(out_dir: Path) -> dict[str, dict[str, Any]]:
    """Per role (file name) its ms per step: each phase, `other`, `wait`, `total` (the
    wall time per step) and `process_cpu` (every thread of the process)."""
    roles: dict[str, dict[str, Any]] = {}
    for path in sorted(Path(out_dir).glob("*.json")):
        s = json.loads(path.read_text())
        n = s.get("steps", 0)
        if not n or "phases_ms" not in s:
            continue
        per = {k: round(v / n, 4) for k, v in s["phases_ms"].items()}
        per["total"] = round(s["wall_ms"] / n, 4)
        per["process_cpu"] = round(s["process_cpu_ms"] / n, 4)
        roles[path.stem] = per
    return roles


def read_traffic(out_dir: Path) -> dict[str, dict[str, dict[str, dict[str, int]]]]:
    """Per role (file name) its transport counts as `dump` wrote them (kind, topic:
    calls, raw, bytes); roles that counted nothing are left out."""
    roles = {}
    for path in sorted(Path(out_dir).glob("*.json")):
        traffic = json.loads(path.read_text()).get("traffic")
        if traffic:
            roles[path.stem] = traffic
    return roles
