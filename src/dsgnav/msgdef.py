"""Message definitions (.msg) as installed, and the lockstep's CDR layouts generated from them.

A message's layout is written once, in its .msg file: the interface files that
`scripts/setup` installs with our message packages (`.venv/share/dsgnav_msgs/msg/`) and a
system ROS keeps under `AMENT_PREFIX_PATH` (`share/<pkg>/msg/<Type>.msg`) are read here,
by the one finder (`interface_file`) and the one parser (`message_fields`). record_node
embeds the definitions in its bags; `MessageLayout` turns the definition of a lockstep
message (a `std_msgs/Header` with a constant frame id, then primitive fields, at most one
primitive sequence among them) into its `dsgnav.cdr.FixedLayout`, the field names in order
and a view type named after the fields, so that a writer, the readers of its bytes and the
view that callbacks read all follow an edited .msg. Layouts are built once (cached) at
first use: packing or reading a message stays one `struct` call for its fixed part.
Nothing here imports rclpy.
"""

from __future__ import annotations

import os
import re
import struct
import sys
from collections import namedtuple
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from keyword import iskeyword
from pathlib import Path
from typing import Any

import numpy as np

from dsgnav.cdr import ENCAPSULATION, CdrReader, FixedLayout

HEADER = "std_msgs/msg/Header"
STRINGS = ("string", "wstring")
# primitive -> struct code (little endian, no padding); strings have no fixed size
STRUCT_CODES = {
    "bool": "?",
    "byte": "B",
    "char": "B",
    "float32": "f",
    "float64": "d",
    "int8": "b",
    "uint8": "B",
    "int16": "h",
    "uint16": "H",
    "int32": "i",
    "uint32": "I",
    "int64": "q",
    "uint64": "Q",
}
PRIMITIVES = frozenset(STRUCT_CODES) | frozenset(STRINGS)
_ARRAY = re.compile(r"\[([^\]]*)\]$")
_NS = 1_000_000_000
_MAX_CACHED = 64  # variants (frame ids, sequence lengths) a layout keeps built
_new = tuple.__new__  # a view of a tuple of its values, without a Python-level call


class DefinitionError(ValueError):
    """A type name, .msg text or installed definition we cannot use (one line: the type
    and what is wrong)."""


# ---- finding the installed definitions ---------------------------------------------------


def normalize_type(type_name: str) -> str:
    """`pkg/Type` or `pkg/msg/Type` -> `pkg/msg/Type` (the rosbag2 spelling)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3:
        return type_name
    raise DefinitionError(f"{type_name}: not a ROS type name (expected pkg/msg/Type)")


def share_dirs() -> list[Path]:
    """Where interface files are installed: this environment's `share` (the venv that
    `scripts/setup` builds our messages into), then each AMENT_PREFIX_PATH prefix's."""
    dirs = [Path(sys.prefix) / "share"]
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            dirs.append(Path(p) / "share")
    return dirs


def interface_file(type_name: str, suffix: str = ".msg") -> Path:
    """The installed `share/<pkg>/<kind>/<Type><suffix>` of a type (`.msg`, `.json`, ...)."""
    pkg, kind, name = normalize_type(type_name).split("/")
    dirs = share_dirs()
    for share in dirs:
        f = share / pkg / kind / f"{name}{suffix}"
        if f.is_file():
            return f
    raise DefinitionError(f"{type_name}: no {suffix} definition found under {dirs[0]}")


# ---- parsing ----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Field:
    """One field of a .msg: its element type (a primitive, or `pkg/msg/Type`), its name,
    and its array suffix (None: one value; '': unbounded sequence; 'N', '<=N')."""

    type: str
    name: str
    array: str | None = None


def message_fields(text: str, pkg: str) -> list[Field]:
    """The fields of a .msg text in order (constants, comments and default values left
    out); message types without a package are `pkg`'s."""
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tok, _, rest = line.partition(" ")
        rest = rest.strip()
        if not rest:
            raise DefinitionError(f"{pkg}: field without a name: {raw.strip()!r}")
        if "=" in rest:
            continue  # a constant (NAME=VALUE), as rosidl reads it
        m = _ARRAY.search(tok)
        base = tok[: m.start()] if m else tok
        base = base.split("<=")[0]  # bounded string
        if base not in PRIMITIVES:
            base = normalize_type(base if "/" in base else f"{pkg}/{base}")
        out.append(Field(base, rest.split()[0], m.group(1) if m else None))
    return out


def dependencies(pkg: str, text: str) -> list[str]:
    """Field types of a .msg text that are messages, as `pkg/msg/Type`, in field order."""
    return [f.type for f in message_fields(text, pkg) if f.type not in PRIMITIVES]


# ---- lockstep layouts -----------------------------------------------------------------


def _struct_after(offset: int, fields: Sequence[Field]) -> struct.Struct:
    """`fields` packed from `offset` (counted from the end of the encapsulation), each
    aligned to its size as CDR pads them, the leading padding included."""
    fmt = ["<"]
    for f in fields:
        code = STRUCT_CODES[f.type]
        size = struct.calcsize(code)
        pad = -offset % size
        fmt.append("x" * pad + code)
        offset += pad + size
    return struct.Struct("".join(fmt))


class MessageLayout:
    """The CDR layout of one message type as its .msg gives it, for a constant frame id.

    `pack(stamp_ns, **fields)` serialises a message from its fields by name (every field
    of `names`, each of its Python type: a function generated from the .msg, so that a
    missing or unknown field is a TypeError naming it, and the values go to one `struct`
    call with no dict built); `read(data)` gives the `view` of a message's bytes (a named
    tuple: `stamp_ns`, then the fields in .msg order, a sequence as a tuple),
    `view_of(msg)` that of a message object. The fields before a sequence (and its length)
    are one `FixedLayout`; the sequence and the fields after it follow its length."""

    __slots__ = (
        "type_name",
        "fields",
        "frame_id",
        "names",
        "view",
        "head",
        "pack",
        "_head_end",
        "_head_pack",
        "_sequence",
        "_dtype",
        "_item",
        "_pad",
        "_elements_at",
        "_tail",
        "_tails",
        "_rests",
        "_frames",
    )
    pack: Callable[..., bytes]

    def __init__(
        self, type_name: str, fields: Sequence[Field], frame_id: str, view: type | None = None
    ) -> None:
        fields = tuple(fields)
        if not fields or fields[0] != Field(HEADER, "header"):
            raise DefinitionError(f"{type_name}: a lockstep layout starts with `{HEADER} header`")
        head: list[Field] = []
        tail: list[Field] = []
        sequence = None
        for f in fields[1:]:
            if not f.name.isidentifier() or iskeyword(f.name) or f.name[0] == "_":
                raise DefinitionError(f"{type_name}: {f.name!r} is not a field name")
            if f.type not in STRUCT_CODES or f.array not in (None, ""):
                kind = f"{f.type}[{f.array}]" if f.array is not None else f.type
                raise DefinitionError(
                    f"{type_name}.{f.name}: {kind} has no fixed layout (primitive fields and"
                    " unbounded sequences only)"
                )
            if f.array == "":
                if sequence is not None:
                    raise DefinitionError(f"{type_name}.{f.name}: a second sequence")
                sequence = f
            else:
                (tail if sequence else head).append(f)
        self.type_name, self.fields, self.frame_id = type_name, fields, frame_id
        self.names = tuple(f.name for f in fields[1:])
        if "stamp_ns" in self.names or len(set(self.names)) < len(self.names):
            raise DefinitionError(f"{type_name}: field names repeat (or one is stamp_ns)")
        if view is None:
            view = namedtuple(f"{type_name.rsplit('/', 1)[-1]}View", ("stamp_ns", *self.names))
            view.__doc__ = f"The fields of one {type_name} and its header stamp in ns."
        self.view = view
        specs = [(STRUCT_CODES[f.type], struct.calcsize(STRUCT_CODES[f.type])) for f in head]
        if sequence is not None:
            specs.append(("I", 4))  # the sequence's length
        self.head = FixedLayout(frame_id, (), *specs)
        self._head_end = self.head.struct.size - len(ENCAPSULATION)
        self._head_pack = self.head.struct.pack
        self._sequence = sequence
        code = STRUCT_CODES[sequence.type] if sequence else "B"
        self._dtype = np.dtype(code).newbyteorder("<")
        self._item = struct.calcsize(code)
        self._pad = bytes(-self._head_end % self._item)  # before a sequence's first element
        self._elements_at = self._head_end + len(self._pad)
        self._tail = tuple(tail)
        # the fields after the sequence, by their start offset modulo 8 (their padding)
        self._tails = tuple(_struct_after(k, tail) for k in range(8))
        self._rests: dict[int, struct.Struct] = {}  # by the sequence's length
        self._frames: dict[str, MessageLayout] = {}
        self.pack = self._packer(head, tail)

    # ---- writing ----

    def _packer(self, head: list[Field], tail: list[Field]) -> Callable[..., bytes]:
        """`pack`: a function of the stamp and the fields by keyword, generated from the
        .msg's names (as `namedtuple` generates its class), calling `struct` once for the
        fixed part."""
        fixed = "".join(f"{f.name}, " for f in head)
        if self._sequence is None:
            ret = f"_pack(_ENC, _sec, _nsec, _CONST, {fixed})"
        else:
            rest = "".join(f"{f.name}, " for f in tail)
            ret = f"_sequence(_sec, _nsec, ({fixed}), {self._sequence.name}, ({rest}))"
        name = self.type_name.rsplit("/", 1)[-1]
        name = name if name.isidentifier() and not iskeyword(name) else "pack"
        params = "".join(f", {n}" for n in self.names)
        src = (
            f"def {name}(stamp_ns{', *' if params else ''}{params}):\n"
            f"    _sec, _nsec = divmod(int(stamp_ns), {_NS})\n"
            f"    return {ret}\n"
        )
        scope = {
            "_pack": self._head_pack,
            "_ENC": ENCAPSULATION,
            "_CONST": self.head.const,
            "_sequence": self._pack_sequence,
        }
        exec(src, scope)  # the source names only the .msg's checked identifiers
        fn = scope[name]
        fn.__doc__ = f"{self.type_name} of this stamp (ns) and these fields, serialised."
        return fn

    def _pack_sequence(
        self, sec: int, nsec: int, head: tuple[Any, ...], values: Any, tail: tuple[Any, ...]
    ) -> bytes:
        a = np.ascontiguousarray(values, dtype=self._dtype).reshape(-1)
        n = a.size
        start = self._head_pack(ENCAPSULATION, sec, nsec, self.head.const, *head, n)
        if not n:
            return start + self._tails[self._head_end % 8].pack(*tail)
        end = self._tails[(self._elements_at + n * self._item) % 8].pack(*tail)
        return b"".join((start, self._pad, memoryview(a).cast("B"), end))

    # ---- reading ----

    def read(self, data: bytes | bytearray | memoryview) -> Any:
        """The view of a message's CDR bytes (little-endian plain CDR, any frame id); None
        for bytes in another encapsulation (for rclpy to read); DefinitionError where they
        are not a message of this layout."""
        v = self.head.unpack(data)  # this layout's frame id: one struct call
        layout = self
        if v is None:
            layout = self._other_frame(data)
            if layout is None:
                return None
            v = layout.head.unpack(data)
            if v is None:
                raise DefinitionError(f"{self.type_name}: {len(data)} bytes are too short")
        stamp = v[1] * _NS + v[2]
        if self._sequence is None:
            return _new(self.view, (stamp, *v[4:]))
        n = v[-1]
        try:
            w = layout._rest(n, len(data)).unpack_from(data, layout.head.struct.size)
        except struct.error:
            raise DefinitionError(f"{self.type_name}: {len(data)} bytes are too short") from None
        return _new(self.view, (stamp, *v[4:-1], w[:n], *w[n:]))

    def _other_frame(self, data: bytes | bytearray | memoryview) -> MessageLayout | None:
        """The layout of the frame id these bytes carry (None: not little-endian CDR)."""
        if bytes(data[:4]) != ENCAPSULATION:
            return None
        try:
            _, frame = CdrReader(bytes(data)).header()
        except (struct.error, UnicodeDecodeError):
            raise DefinitionError(
                f"{self.type_name}: {len(data)} bytes do not start with a header"
            ) from None
        layout = self._frames.get(frame)
        if layout is None:
            layout = MessageLayout(self.type_name, self.fields, frame, self.view)
            if len(self._frames) < _MAX_CACHED:
                self._frames[frame] = layout
        return layout

    def _rest(self, n: int, size: int) -> struct.Struct:
        """The sequence of `n` elements and the fields after it (from the head's end), for
        bytes of `size` (a length past their end is refused before a struct is built)."""
        s = self._rests.get(n)
        if s is None:
            if n and len(ENCAPSULATION) + self._elements_at + n * self._item > size:
                raise DefinitionError(f"{self.type_name}: {size} bytes, a sequence of {n}")
            start = self._elements_at if n else self._head_end
            code = STRUCT_CODES[self._sequence.type]  # type: ignore[union-attr]
            tail = self._tails[(start + n * self._item) % 8].format[1:]
            s = struct.Struct(f"<{'x' * (start - self._head_end)}{n}{code}{tail}")
            if len(self._rests) < _MAX_CACHED:
                self._rests[n] = s
        return s

    def view_of(self, msg: Any) -> Any:
        """The view of a message object (rclpy's, or any with the same attributes)."""
        stamp = msg.header.stamp
        seq = self._sequence.name if self._sequence else None
        values = (tuple(getattr(msg, n)) if n == seq else getattr(msg, n) for n in self.names)
        return _new(self.view, (int(stamp.sec) * _NS + int(stamp.nanosec), *values))


def layout_of_text(type_name: str, text: str, frame_id: str) -> MessageLayout:
    """The layout of a .msg text (e.g. a scratch copy of an installed one)."""
    t = normalize_type(type_name)
    return MessageLayout(t, message_fields(text, t.split("/")[0]), frame_id)


@cache
def message_layout(type_name: str, frame_id: str) -> MessageLayout:
    """The layout of an installed message type, built once per (type, frame id)."""
    return layout_of_text(type_name, interface_file(type_name).read_text(), frame_id)
