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
status, observation and command). Nothing here imports rclpy.
"""

from __future__ import annotations

import struct
from typing import Any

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
        import numpy as np

        a = np.ascontiguousarray(values, dtype=np.dtype(dtype).newbyteorder("<")).reshape(-1)
        self.align(4)
        self.buf += _U32.pack(a.size)
        if a.size:
            self.align(min(a.itemsize, 8))
            self.buf += memoryview(a).cast("B")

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
        import numpy as np

        (n,) = self.unpack(_U32, 4)
        dt = np.dtype(dtype)
        if n:
            self.pos += -(self.pos - 4) % min(dt.itemsize, 8)
        end = self.pos + n * dt.itemsize
        if end > len(self.data):
            raise ValueError(f"CDR sequence of {n} x {dt} runs past the message's end")
        a = np.frombuffer(self.data, dt.newbyteorder("<"), n, self.pos).astype(dt)
        self.pos = end
        return a
