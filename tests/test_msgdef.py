"""dsgnav.msgdef: the one finder and parser of installed .msg files, and the lockstep
layouts generated from them: an edited .msg is followed by sim_node's status writer, the
readers of its bytes and the view (tests/test_ros_convert.py checks the installed
layouts against rclpy's serialisation)."""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest

from dsgnav import msgdef

SCENE, SEED = "office-1", 3


def _installed(type_name: str) -> str:
    return msgdef.interface_file(type_name).read_text()


def _edited(text: str, *edits: tuple[str, str]) -> str:
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


@pytest.fixture
def scratch_share(tmp_path, monkeypatch):
    """A share dir searched before the installed ones; returns a function that writes a
    scratch `dsgnav_msgs/msg/<Type>.msg` there. The cached layouts are dropped before and
    after, so the nodes' own writers and readers build theirs from the scratch file."""
    from dsgnav import ros_convert

    share = tmp_path / "share"
    installed = msgdef.share_dirs
    monkeypatch.setattr(msgdef, "share_dirs", lambda: [share, *installed()])

    def clear() -> None:
        msgdef.message_layout.cache_clear()
        ros_convert.status_layout.cache_clear()
        ros_convert.command_layout.cache_clear()

    def write(type_name: str, text: str) -> Path:
        f = share / "dsgnav_msgs" / "msg" / f"{type_name}.msg"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
        clear()
        return f

    clear()
    yield write
    clear()


@pytest.fixture(scope="module")
def step():
    """The arguments of `episode_status_cdr` after a few steps (a fractional reward that
    float32 rounds)."""
    from sim_node.sim import OfficeSim

    sim = OfficeSim()
    sim.reset(SCENE, SEED)
    ret = 0.0
    for a in (0, 1, 0, 0):
        r = sim.step(a)
        ret += r.reward
    assert float(np.float32(r.reward)) != r.reward
    return (4, 0, r.reward, ret, r.collision, False, r.metrics, 12_000_000_345)


def _cdr_writer_bytes(layout: msgdef.MessageLayout, stamp: int, values: dict) -> bytes:
    """The message written field by field by `CdrWriter` (its own alignment code, not the
    layout's precomputed struct), in the layout's .msg order."""
    from dsgnav.cdr import CdrWriter

    w = CdrWriter()
    w.header(stamp, layout.frame_id)
    for f in layout.fields[1:]:
        code = msgdef.STRUCT_CODES[f.type]
        if f.array == "":
            w.sequence(np.asarray(values[f.name]), np.dtype(code))
        else:
            w.pack(struct.Struct("<" + code), struct.calcsize(code), values[f.name])
    return w.finish()


def test_message_fields_reads_what_rosidl_reads():
    """Fields in order with their types (qualified), arrays and bounds; constants,
    comments and default values are not fields."""
    text = (
        "# a comment line\n"
        "uint8 FORWARD=0   # constant\n"
        "string NAME = 'a # b'\n"
        "std_msgs/Header header\n"
        "Other local       # same package\n"
        "geometry_msgs/msg/Pose pose\n"
        "float32[] probs\n"
        "uint8[4] fixed\n"
        "string<=8 short_name\n"
        "int32[<=3] few 1  # default value\n"
        "float64 x 0.5\n"
    )
    got = msgdef.message_fields(text, "pkg")
    assert got == [
        msgdef.Field("std_msgs/msg/Header", "header"),
        msgdef.Field("pkg/msg/Other", "local"),
        msgdef.Field("geometry_msgs/msg/Pose", "pose"),
        msgdef.Field("float32", "probs", ""),
        msgdef.Field("uint8", "fixed", "4"),
        msgdef.Field("string", "short_name"),
        msgdef.Field("int32", "few", "<=3"),
        msgdef.Field("float64", "x"),
    ]
    assert msgdef.dependencies("pkg", text) == [
        "std_msgs/msg/Header",
        "pkg/msg/Other",
        "geometry_msgs/msg/Pose",
    ]
    with pytest.raises(msgdef.DefinitionError, match="field without a name"):
        msgdef.message_fields("uint8\n", "pkg")


def test_one_finder_for_the_layouts_and_the_recorder(tmp_path, monkeypatch):
    """A type installed under an AMENT_PREFIX_PATH prefix is found by `interface_file`,
    and record_node's bag schema of it is that text with its dependency's appended;
    an unknown type is one clear error in both."""
    from record_node.bag import BagError
    from record_node.definitions import message_definition

    f = tmp_path / "share" / "scratch_msgs" / "msg" / "Ping.msg"
    f.parent.mkdir(parents=True)
    f.write_text("std_msgs/Header header\nuint32 seq\n")
    prefixes = [str(tmp_path), *filter(None, [os.environ.get("AMENT_PREFIX_PATH")])]
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(prefixes))
    assert msgdef.interface_file("scratch_msgs/Ping") == f
    schema = message_definition("scratch_msgs/msg/Ping")
    assert schema.startswith("std_msgs/Header header\nuint32 seq\n")
    assert f"MSG: std_msgs/msg/Header\n{_installed('std_msgs/msg/Header').rstrip()}" in schema
    layout = msgdef.message_layout("scratch_msgs/msg/Ping", "map")
    assert layout.read(layout.pack(5, seq=9)) == (5, 9)
    with pytest.raises(msgdef.DefinitionError, match="scratch_msgs/msg/Pong: no .msg"):
        msgdef.interface_file("scratch_msgs/msg/Pong")
    with pytest.raises(BagError, match="scratch_msgs/msg/Pong: no .msg"):
        message_definition("scratch_msgs/msg/Pong")
    with pytest.raises(BagError, match="not a ROS type name"):
        message_definition("Pong")


def test_layouts_refuse_what_has_no_fixed_layout():
    """A string, a nested message, a fixed array, a second sequence, or no header first:
    one error naming the type and the field."""
    for body, said in (
        ("string name\n", "Bad.name: string has no fixed layout"),
        ("geometry_msgs/Pose pose\n", "Bad.pose: geometry_msgs/msg/Pose has no fixed"),
        ("uint8[4] fixed\n", r"Bad.fixed: uint8\[4\] has no fixed layout"),
        ("uint8[] a\nuint8[] b\n", "Bad.b: a second sequence"),
    ):
        with pytest.raises(msgdef.DefinitionError, match=said):
            msgdef.layout_of_text("x_msgs/Bad", "std_msgs/Header header\n" + body, "map")
    with pytest.raises(msgdef.DefinitionError, match="starts with `std_msgs/msg/Header header`"):
        msgdef.layout_of_text("x_msgs/Bad", "uint32 seq\n", "map")


def test_the_fields_after_a_sequence_align_by_its_length():
    """A float64 after a uint8[] starts 8-aligned wherever the sequence ends: for every
    length (and frame id), `pack` writes CdrWriter's bytes and `read` gives the values."""
    text = "std_msgs/Header header\nuint8 a\nuint8[] s\nbool b\nfloat64 d\nuint16 e\n"
    for frame in ("map", "base_link", ""):
        layout = msgdef.layout_of_text("x_msgs/Mixed", text, frame)
        sizes = set()
        for n in range(10):
            values = {"a": 200, "s": tuple(range(n)), "b": True, "d": -0.125, "e": 513}
            data = layout.pack(3_000_000_007, **values)
            assert data == _cdr_writer_bytes(layout, 3_000_000_007, values), (frame, n)
            assert layout.read(data) == (3_000_000_007, *values.values())
            assert layout.read(data)._asdict() == {"stamp_ns": 3_000_000_007, **values}
            sizes.add(len(data) - n)
        assert len(sizes) > 1  # the padding before `d` changes with the length


def test_an_edited_status_msg_is_followed_by_the_writer_and_the_readers(scratch_share, step):
    """EpisodeStatus.msg with `reward` float32 -> float64 and `action` moved to the end:
    sim_node's `episode_status_cdr` writes the new layout (CdrWriter's bytes, 109 bytes
    where the installed one has 108: reward now starts 8-aligned at 32, and the uint8 at
    the end adds one byte after the last float64 at 104), `episode_status` reads it into a
    view of the new field order, and the reward travels unrounded."""
    from dsgnav.ros_convert import episode_status, status_layout
    from sim_node import ros_convert as conv

    installed = conv.episode_status_cdr(*step)
    assert len(installed) == 4 + 104  # header 16, ..., target_floor_covered ends at 104
    text = _edited(
        _installed("dsgnav_msgs/msg/EpisodeStatus"),
        ("float32 reward", "float64 reward"),
        ("uint8 action ", "# (action moved to the end) "),
    )
    scratch_share("EpisodeStatus", text + "uint8 action\n")
    layout = status_layout()
    assert layout.names[-1] == "action" and layout.names[2] == "reward"
    data = conv.episode_status_cdr(*step)
    assert len(data) == 4 + 105
    s = episode_status(data)
    assert type(s) is layout.view and s._fields[-1] == "action"
    assert s.reward == step[2] and s.episode_return == float(np.float32(step[3]))
    assert (s.episode_id, s.action, s.stamp_ns) == (4, 0, step[-1])
    assert conv.metrics_from_status(s) == step[6]
    assert data == _cdr_writer_bytes(layout, s.stamp_ns, s._asdict())
    with pytest.raises(msgdef.DefinitionError, match="108 bytes are too short"):
        episode_status(installed)  # the installed layout's bytes are not this one's
    msg = conv.episode_status_msg(*step)  # the rclpy message is filled from the same fields
    assert (msg.reward, msg.action) == (step[2], 0)


def test_an_added_status_field_is_refused_by_the_writer_until_it_is_named(scratch_share, step):
    """A float64 added after `done`: the layout packs and reads it (116 bytes: `battery`
    8-aligned at 48, `collisions` at 56, then the float64s from 64), while sim_node's
    writer, whose one list of fields does not name it, refuses with a TypeError saying
    which field."""
    from dsgnav.ros_convert import episode_status, status_layout
    from sim_node import ros_convert as conv

    real = episode_status(conv.episode_status_cdr(*step))._asdict()
    stamp = real.pop("stamp_ns")
    text = _edited(
        _installed("dsgnav_msgs/msg/EpisodeStatus"),
        ("bool done ", "bool done\nfloat64 battery #"),
    )
    scratch_share("EpisodeStatus", text)
    with pytest.raises(TypeError, match="'battery'"):
        conv.episode_status_cdr(*step)
    layout = status_layout()
    data = layout.pack(stamp, **real, battery=0.75)
    assert len(data) == 4 + 112
    assert data == _cdr_writer_bytes(layout, stamp, {**real, "battery": 0.75})
    s = episode_status(data)
    assert s.battery == 0.75 and s._fields.index("battery") == s._fields.index("done") + 1
    assert {k: v for k, v in s._asdict().items() if k not in ("battery", "stamp_ns")} == real
    with pytest.raises(TypeError, match="'no_such_field'"):
        layout.pack(stamp, **real, battery=0.75, no_such_field=1)


def test_an_edited_command_msg_is_followed_by_the_writer_and_the_readers(scratch_share):
    """DiscreteCommand.msg with `step` uint32 -> uint16 and `value` moved before the
    sequence: `discrete_command_cdr` and `discrete_command` follow (60 bytes for three
    probabilities where the installed layout has 64: value at 36 right after the uint8,
    the sequence's length at 40; 48 for none, where it had 52)."""
    from dsgnav.ros_convert import command_layout, discrete_command, discrete_command_cdr

    probs = np.asarray((0.25, 0.5, 0.25), np.float32)
    assert len(discrete_command_cdr(5_000_000_001, 7, 12, 2, probs, -1.5)) == 64
    assert len(discrete_command_cdr(5_000_000_001, 7, 12, 2, (), -1.5)) == 52
    text = _edited(
        _installed("dsgnav_msgs/msg/DiscreteCommand"),
        ("uint32 step", "uint16 step"),
        ("float32 value ", "# (value moved before the sequence) "),
        ("float32[] action_probs", "float32 value\nfloat32[] action_probs"),
    )
    scratch_share("DiscreteCommand", text)
    layout = command_layout()
    assert layout.names == ("episode_id", "step", "action", "value", "action_probs")
    for p, size in ((probs, 60), ((), 48)):
        data = discrete_command_cdr(5_000_000_001, 7, 12, 2, p, -1.5)
        assert len(data) == size
        c = discrete_command(data)
        assert c == (5_000_000_001, 7, 12, 2, -1.5, tuple(np.float32(p).tolist()))
        assert data == _cdr_writer_bytes(layout, c.stamp_ns, c._asdict())
    with pytest.raises(struct.error):  # the uint16 step of the scratch .msg
        discrete_command_cdr(5_000_000_001, 7, 2**16, 2, probs, math.nan)


def test_reading_bytes_that_are_not_the_message_is_one_error():
    """Bytes cut short (in the head or in the sequence), or a sequence length past the
    end: DefinitionError; another encapsulation: None (for rclpy to read)."""
    from dsgnav.ros_convert import command_layout, status_layout

    status, command = status_layout(), command_layout()
    data = command.pack(1, episode_id=1, step=2, action=0, action_probs=(0.5, 0.5), value=0.0)
    for cut in (data[:-1], data[:-6], data[:30], data[:-12] + struct.pack("<I", 2**31)):
        with pytest.raises(msgdef.DefinitionError, match="DiscreteCommand: .* bytes"):
            command.read(cut)
    with pytest.raises(msgdef.DefinitionError, match="EpisodeStatus: 10 bytes"):
        status.read(data[:10])
    assert status.read(b"\x00\x00\x00\x00" + data[4:]) is None
