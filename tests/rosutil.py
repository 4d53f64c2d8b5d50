"""Helpers for tests that cross real OS processes over DDS (no mocks)."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parent


@contextlib.contextmanager
def peer(*args: str, ready: str = "READY", timeout: float = 30.0) -> Iterator[subprocess.Popen]:
    """Run `tests/ros_peer.py ARGS` in its own process until the block ends."""
    proc = subprocess.Popen(
        [sys.executable, str(TESTS / "ros_peer.py"), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + timeout
        lines = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                raise RuntimeError(f"peer {args} exited early:\n{''.join(lines)}")
            lines.append(line)
            if line.strip() == ready:
                break
        else:
            raise TimeoutError(f"peer {args} not ready:\n{''.join(lines)}")
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def spin_until(
    node,
    done: Callable[[], bool],
    timeout: float = 20.0,
    tick: Callable[[], None] | None = None,
    every: float = 0.2,
) -> bool:
    """Spin `node` until `done()` or the timeout; call `tick()` every `every` seconds."""
    import rclpy

    deadline = time.monotonic() + timeout
    next_tick = 0.0
    while time.monotonic() < deadline:
        if done():
            return True
        if tick is not None and time.monotonic() >= next_tick:
            tick()
            next_tick = time.monotonic() + every
        rclpy.spin_once(node, timeout_sec=0.05)
    return done()


# ---- random message content and field-by-field comparison --------------------------------

_INT_RANGES = {
    "int8": (-128, 127),
    "uint8": (0, 255),
    "octet": (0, 255),
    "byte": (0, 255),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
_NP = {
    "float": np.float32,
    "double": np.float64,
    "int8": np.int8,
    "uint8": np.uint8,
    "octet": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
}


def _scalar(t: str, rng: np.random.Generator):
    if t in ("float", "double"):
        return float(np.float32(rng.normal() * 100))
    if t == "boolean":
        return bool(rng.integers(2))
    if t in _INT_RANGES:
        lo, hi = _INT_RANGES[t]
        return int(rng.integers(lo, hi, endpoint=True, dtype=np.uint64 if lo == 0 else np.int64))
    if t == "string":
        return "".join(rng.choice(list("abcxyz-_09 ")) for _ in range(int(rng.integers(0, 12))))
    raise TypeError(t)


def fill_random(msg, rng: np.random.Generator, n: int = 17):
    """Give every field of a ROS message (recursively) a random value; arrays of length n."""
    import importlib
    import re

    for name, t in msg.get_fields_and_field_types().items():
        fixed = re.fullmatch(r"(.+)\[(\d+)\]", t)
        if t.startswith("sequence<") or fixed:
            inner = fixed.group(1) if fixed else t[len("sequence<") : -1].split(",")[0]
            size = int(fixed.group(2)) if fixed else n
            if "/" in inner:  # a sequence of messages: keep nesting small
                pkg, typ = inner.split("/")
                cls = getattr(importlib.import_module(f"{pkg}.msg"), typ)
                setattr(
                    msg,
                    name,
                    [
                        fill_random(cls(), rng, max(1, n // 4))
                        for _ in range(size if fixed else max(1, n // 4))
                    ],
                )
                continue
            if inner in _NP:
                dt = _NP[inner]
                if np.issubdtype(dt, np.floating):
                    val = rng.normal(size=size).astype(dt) * 50
                else:
                    info = np.iinfo(dt)
                    val = rng.integers(info.min, info.max, size=size, dtype=dt, endpoint=True)
                setattr(msg, name, val)
            else:
                setattr(msg, name, [_scalar(inner, rng) for _ in range(size)])
        elif "/" in t:
            pkg, typ = t.split("/")
            sub = getattr(importlib.import_module(f"{pkg}.msg"), typ)()
            fill_random(sub, rng, n)
            setattr(msg, name, sub)
        else:
            setattr(msg, name, _scalar(t, rng))
    return msg


def assert_same(a, b, path: str = "") -> None:
    """Field-by-field equality of two ROS messages (numpy arrays compared exactly)."""
    assert type(a) is type(b), f"{path}: {type(a)} != {type(b)}"
    for name, t in a.get_fields_and_field_types().items():
        va, vb = getattr(a, name), getattr(b, name)
        where = f"{path}.{name}"
        if "/" in t and not t.startswith("sequence<"):
            assert_same(va, vb, where)
        elif isinstance(va, np.ndarray) or t.startswith("sequence<") or "[" in t:
            na, nb = np.asarray(va), np.asarray(vb)
            assert na.shape == nb.shape, f"{where}: shape {na.shape} != {nb.shape}"
            assert np.array_equal(na, nb), f"{where}: arrays differ"
        else:
            assert va == vb, f"{where}: {va!r} != {vb!r}"


def to_plain(msg):
    """Any decoded ROS message (rclpy, rosbags dataclass, mcap_ros2 namespace) as nested
    dicts / lists with numpy arrays for primitive arrays, so that readers can be compared."""
    import array
    import dataclasses

    if hasattr(msg, "get_fields_and_field_types"):
        names = list(msg.get_fields_and_field_types())
    elif dataclasses.is_dataclass(msg):
        names = [
            f.name
            for f in dataclasses.fields(msg)  # not __msgtype__, not constants
            if not f.name.startswith("__") and f.name == f.name.lower()
        ]
    elif hasattr(msg, "__slots__") and not isinstance(msg, np.generic):
        names = list(msg.__slots__)
    else:
        if isinstance(msg, bytes | bytearray):
            return np.frombuffer(bytes(msg), np.uint8)
        if isinstance(msg, array.array | np.ndarray):
            return np.asarray(msg)
        if isinstance(msg, list | tuple):
            if msg and not isinstance(msg[0], bool | int | float | str | np.generic):
                return [to_plain(m) for m in msg]
            return np.asarray(msg)
        return msg.item() if isinstance(msg, np.generic) else msg
    return {n: to_plain(getattr(msg, n)) for n in names}


def assert_plain_equal(a, b, path: str = "") -> None:
    """Exact equality of two `to_plain` trees (array dtypes may differ, values may not;
    NaN equals NaN, e.g. the `value` of a command from a policy without a critic)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: fields differ"
        for k in a:
            assert_plain_equal(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_plain_equal(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        na, nb = np.asarray(a), np.asarray(b)
        nan = na.dtype.kind == nb.dtype.kind == "f"
        assert na.size == nb.size and np.array_equal(na.ravel(), nb.ravel(), equal_nan=nan), (
            f"{path}: arrays differ"
        )
    else:
        both_nan = isinstance(a, float) and isinstance(b, float) and a != a and b != b
        assert a == b or both_nan, f"{path}: {a!r} != {b!r}"
