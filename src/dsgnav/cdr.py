"""Serialising a few hot messages straight to CDR bytes, as rclpy would serialise them.

`Publisher.publish` also takes the serialised bytes of a message (`publish_raw`): the
middleware sends them as they are. Building those bytes here, from plain values, skips
what a message costs in Python before it reaches DDS (the generated setters' checks, the
conversion of the Python message to its C struct, the serialisation): about as much CPU
as the DDS write itself for the simulator's per-step messages (`dsgnav bench loop`).

The encoding is that of ROS 2's Fast DDS (rmw_fastrtps): plain CDR, little endian (the
encapsulation header 00 01 00 00), each primitive aligned to its own size (at most 8)
counted from the end of that header; a string is its uint32 length including the
terminating NUL, the bytes and the NUL; a sequence its uint32 length and its elements.
Callers check their bytes against `rclpy.serialization.serialize_message` of the same
message in the tests, so that subscribers cannot tell the two apart. `CdrReader` reads
such bytes back, for the fields a callback needs from a message that rclpy would take much
longer to build as a Python object (nav_msgs/Odometry: 16 nested messages; the lockstep's
status, observation and command). `FixedLayout` packs a message whose frame id and field
offsets never change (odometry, IMU, status, an image's head) in one `struct` call: the
same bytes as `CdrWriter`, without its per-field Python; the lockstep's status and command
layouts are generated from their .msg files (`dsgnav.msgdef.MessageLayout`), not written
here. Nothing here imports rclpy.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_PAD = bytes(8)
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


class CdrWriter:
    """Appends CDR-encoded fields to one message's bytes; `bytes()` or `finish(data)`
    returns them."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def align(self, n: int) -> None:
        """Pad to a multiple of `n` bytes (from the end of the encapsulation header)."""
        pad = -(len(self.buf) - 4) % n
        if pad:
            self.buf += _PAD[:pad]

    def pack(self, fmt: struct.Struct, align: int, *values: Any) -> None:
        """Fields of one size class packed by `fmt` (little endian, no padding of its
        own), aligned to `align` first: e.g. three float64 as `Struct('<3d')`, 8."""
        self.align(align)
        self.buf += fmt.pack(*values)

    def string(self, s: str) -> None:
        raw = s.encode()
        self.align(4)
        self.buf += _U32.pack(len(raw) + 1)
        self.buf += raw
        self.buf += b"\x00"

    def header(self, stamp_ns: int, frame_id: str) -> None:
        """std_msgs/Header: the stamp (int32 sec, uint32 nanosec) and the frame id."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        self.align(4)
        self.buf += _STAMP.pack(sec, nsec)
        self.string(frame_id)

    def sequence(self, values: Any, dtype: Any) -> None:
        """A sequence of one primitive type: its length, then its elements (`values` as
        `dtype`, little endian), aligned to their size."""
        _, little, _, align = _sequence_types(dtype)
        a = np.ascontiguousarray(values, dtype=little).reshape(-1)
        buf = self.buf
        pad = -(len(buf) - 4) % 4
        if pad:
            buf += _PAD[:pad]
        buf += _U32.pack(a.size)
        if a.size:
            pad = -(len(buf) - 4) % align
            if pad:
                buf += _PAD[:pad]
            buf += memoryview(a).cast("B")

    def finish(self, data: Any = None) -> bytes:
        """The message's bytes; `data` (any buffer: a contiguous numpy array, bytes) is a
        trailing uint8 sequence, added in the same copy."""
        if data is None:
            return bytes(self.buf)
        view = memoryview(data).cast("B")
        self.align(4)
        self.buf += _U32.pack(view.nbytes)
        return b"".join((self.buf, view))


class CdrReader:
    """Reads fields of one message's CDR bytes in order (the layout `CdrWriter` writes);
    for the few fields a hot callback needs, without building the Python message."""

    __slots__ = ("data", "pos")

    def __init__(self, data: bytes) -> None:
        if data[:4] != ENCAPSULATION:
            raise ValueError(f"not little-endian plain CDR (encapsulation {data[:4].hex()})")
        self.data, self.pos = data, 4

    def unpack(self, fmt: struct.Struct, align: int) -> tuple[Any, ...]:
        """Fields of one size class (see `CdrWriter.pack`)."""
        self.pos += -(self.pos - 4) % align
        out = fmt.unpack_from(self.data, self.pos)
        self.pos += fmt.size
        return out

    def string(self) -> str:
        (n,) = self.unpack(_U32, 4)
        s = self.data[self.pos : self.pos + n - 1].decode()
        self.pos += n
        return s

    def header(self) -> tuple[int, str]:
        """std_msgs/Header: (stamp ns, frame id)."""
        sec, nsec = self.unpack(_STAMP, 4)
        return sec * 1_000_000_000 + nsec, self.string()

    def sequence(self, dtype: Any) -> Any:
        """A sequence of one primitive type (see `CdrWriter.sequence`) as a new, writable
        numpy array of `dtype` (native byte order)."""
        dt, little, size, align = _sequence_types(dtype)
        data, pos = self.data, self.pos
        pos += -(pos - 4) % 4
        (n,) = _U32.unpack_from(data, pos)
        pos += 4
        if n:
            pos += -(pos - 4) % align
        end = pos + n * size
        if end > len(data):
            raise ValueError(f"CDR sequence of {n} x {dt} runs past the message's end")
        a = np.frombuffer(data, little, n, pos).astype(dt)
        self.pos = end
        return a


_SEQUENCE_TYPES: dict[Any, tuple[Any, Any, int, int]] = {}


def _sequence_types(dtype: Any) -> tuple[Any, Any, int, int]:
    """(native dtype, little-endian dtype, item size, alignment) of a sequence's elements,
    built once per element type (a hot reader reads several sequences per message)."""
    got = _SEQUENCE_TYPES.get(dtype)
    if got is None:
        dt = np.dtype(dtype)
        got = _SEQUENCE_TYPES[dtype] = (dt, dt.newbyteorder("<"), dt.itemsize, min(dt.itemsize, 8))
    return got


class FixedLayout:
    """One message type whose layout is fixed: a header with a constant frame id (and any
    constant strings right after it), then fields of constant offsets. The padding
    `CdrWriter` would insert is computed once, so `pack(stamp_ns, *values)` is a single
    `struct` call giving `CdrWriter`'s bytes (the pad bytes are zero, as it writes them).

    `fields` are (struct format without byte order, alignment) pairs, e.g. ("3d", 8)."""

    __slots__ = ("struct", "const")

    def __init__(self, frame_id: str, strings: tuple[str, ...], *fields: tuple[str, int]) -> None:
        w = CdrWriter()
        w.header(0, frame_id)
        for s in strings:
            w.string(s)
        self.const = bytes(w.buf[4 + _STAMP.size :])  # the strings, after the stamp
        pos = len(w.buf) - 4  # offsets count from the end of the encapsulation header
        fmt = [f"<4s{_STAMP.format[1:]}{len(self.const)}s"]
        for f, align in fields:
            pad = -pos % align
            fmt.append("x" * pad + f)
            pos += pad + struct.calcsize("<" + f)
        self.struct = struct.Struct("".join(fmt))

    def pack(self, stamp_ns: int, *values: Any) -> bytes:
        """The message of this stamp and these field values, serialised."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return self.struct.pack(ENCAPSULATION, sec, nsec, self.const, *values)

    def unpack(self, data: bytes) -> tuple[Any, ...] | None:
        """The fields of a message of this layout: (encapsulation, sec, nanosec, the
        constant bytes, then the field values); None where `data` is not one (another
        encapsulation or frame id, too short), for the caller to read field by field."""
        if len(data) < self.struct.size:
            return None
        v = self.struct.unpack_from(data)
        if v[0] != ENCAPSULATION or v[3] != self.const:
            return None
        return v
