"""record_node.writer.BagWriter lays out MCAP as mcap's own public Writer does, without
touching mcap: byte for byte the same file, mcap's module globals left alone, and the
versions it was tested with pinned."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
import yaml

from record_node.bag import BagError
from record_node.writer import BagWriter

ROOT = Path(__file__).resolve().parents[1]
# (topic, type): two topics of one type share a schema; the third is added mid-stream
TOPICS = [
    ("/odom", "nav_msgs/msg/Odometry"),
    ("/command", "dsgnav_msgs/msg/DiscreteCommand"),
    ("/episode/status", "dsgnav_msgs/msg/EpisodeStatus"),
    ("/camera/color/image_raw", "sensor_msgs/msg/Image"),
    ("/camera/depth/image_raw", "sensor_msgs/msg/Image"),
]
LATE = 3  # TOPICS[LATE:] are added after the first chunks are written


def _messages() -> list[tuple[str, bytes, int, int]]:
    """Messages of every size class, log times not monotonic, some without publish time."""
    out, t = [], 10**18
    for i in range(400):
        name = TOPICS[i % len(TOPICS)][0] if i >= 150 else TOPICS[i % LATE][0]
        size = (57_000 if "image" in name else 700) + (i * 37) % 900
        t += 1 + (i * 7) % 13 - (5 if i % 11 == 0 else 0)
        out.append((name, bytes([i % 251]) * size, t, t - 3 if i % 3 else 0))
    return out


def _ours(out: Path, compression: str) -> tuple[bytes, dict]:
    """The messages through BagWriter (write and write_batch, closed and flushed chunks)."""
    msgs = _messages()
    bag = BagWriter(out, chunk_size=150_000, compression=compression, mcap_name="bag_0.mcap")
    for name, typ in TOPICS[:LATE]:
        bag.add_topic(name, typ, [])
    for i in range(0, len(msgs), 10):
        if i == 150:
            for name, typ in TOPICS[LATE:]:
                bag.add_topic(name, typ, [])
        if i % 20:
            bag.write_batch(msgs[i : i + 10])
        else:
            for m in msgs[i : i + 10]:
                bag.write(*m)
        if i % 70 == 60:
            bag.flush()
    info = bag.metadata()
    bag.close()
    return (out / "bag_0.mcap").read_bytes(), info


def _mcaps(out: Path, compression: str, info: dict) -> bytes:
    """The same bag through mcap's public Writer, as a user of its API would write it."""
    from mcap.writer import CompressionType, Writer

    from dsgnav import __version__
    from record_node.definitions import channel_metadata, message_definition

    comp = {"lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    with open(out, "wb") as f:
        w = Writer(f, chunk_size=150_000, compression=comp)
        w.start(profile="ros2", library=f"dsgnav {__version__} (rosbag2 mcap layout)")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}

        def add(name: str, typ: str) -> None:
            if typ not in schemas:
                schemas[typ] = w.register_schema(typ, "ros2msg", message_definition(typ).encode())
            channels[name] = w.register_channel(
                name, "cdr", schemas[typ], channel_metadata(typ, [])
            )

        for name, typ in TOPICS[:LATE]:
            add(name, typ)
        msgs, seq = _messages(), dict.fromkeys(channels, 0)
        for i in range(0, len(msgs), 10):
            if i == 150:
                for name, typ in TOPICS[LATE:]:
                    add(name, typ)
                    seq[name] = 0
            for name, data, log_time, publish_time in msgs[i : i + 10]:
                w.add_message(channels[name], log_time, data, publish_time or log_time, seq[name])
                seq[name] += 1
            if i % 70 == 60:
                w.flush()
        serialized = yaml.safe_dump(info, sort_keys=False)
        w.add_metadata("rosbag2", {"serialized_metadata": serialized, "ROS_DISTRO": "jazzy"})
        w.finish()
    return out.read_bytes()


@pytest.mark.parametrize("compression", ["none", "lz4"])
def test_bag_is_byte_for_byte_what_mcaps_writer_writes(tmp_path, compression):
    """Header, schemas and channels in the chunks, full and flushed chunks, message indexes,
    the rosbag2 metadata record, summary, CRCs and footer: mcap's public Writer's bytes.
    (zstd is compared by test_chunks_are_zstd_at_rosbag2s_level: mcap's Writer has no level 1.)"""
    ours, info = _ours(tmp_path / "ours", compression)
    assert ours.count(b"nav_msgs/msg/Odometry") >= 2  # a real bag: schema in a chunk + summary
    assert ours == _mcaps(tmp_path / "mcaps.mcap", compression, info)


def test_bag_reads_back_with_mcaps_reader_and_crcs(tmp_path):
    """mcap's reader (CRCs checked) gets every message, in order, and the summary's counts."""
    from mcap.reader import make_reader

    _ours(tmp_path / "bag", "zstd")
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        stats = reader.get_summary().statistics
        got = [(c.topic, m.data, m.log_time, m.publish_time) for _, c, m in reader.iter_messages()]
    want = sorted(_messages(), key=lambda m: m[2])
    assert got == [(n, d, lt, pt or lt) for n, d, lt, pt in want]
    assert stats.message_count == len(want) and stats.schema_count == 4
    assert stats.message_start_time == want[0][2] and stats.message_end_time == want[-1][2]


def test_writing_leaves_mcap_as_it_is(tmp_path):
    """BagWriter patches nothing of mcap: its writer still compresses with the zstandard
    module, at zstandard's default level, in the same process."""
    import io

    import mcap.writer
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    _ours(tmp_path / "bag", "zstd")
    assert mcap.writer.zstandard is zstandard
    buf = io.BytesIO()
    w = mcap.writer.Writer(buf)
    w.start()
    w.add_message(w.register_channel("/x", "cdr", 0), 1, b"\x00" * 5000, 1)
    w.finish()
    buf.seek(0)
    [chunk] = [r for r in StreamReader(buf, emit_chunks=True).records if isinstance(r, Chunk)]
    raw = zstandard.ZstdDecompressor().decompress(chunk.data)
    assert chunk.data == zstandard.compress(raw)  # zstandard's default (3), not our level 1


def test_unknown_compression_is_one_clear_error(tmp_path):
    """A compression the writer does not know: BagError naming it, and no bag directory."""
    with pytest.raises(BagError, match="'gzip'.*zstd, lz4, none"):
        BagWriter(tmp_path / "bag", compression="gzip")
    assert not (tmp_path / "bag").exists()


def test_pinned_versions_are_the_locked_ones():
    """Every exact pin of pyproject.toml (dependencies and the test extra) is the version
    requirements.lock installs, and the record path's packages are pinned exactly."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    specs = project["dependencies"] + [
        s for e in project["optional-dependencies"].values() for s in e
    ]
    lock = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if "==" in line and not line.startswith("#"):
            name, version = line.split("==")
            lock[re.sub(r"[-_.]+", "-", name).lower()] = version.strip()
    pins = {}
    for spec in specs:
        m = re.fullmatch(r"([A-Za-z0-9_.-]+)==([^,;\s]+)", spec)
        if m:
            pins[re.sub(r"[-_.]+", "-", m[1]).lower()] = m[2]
    assert {"mcap", "zstandard", "lz4", "rosbags", "pyyaml", "mcap-ros2-support"} <= pins.keys()
    assert {n: v for n, v in pins.items() if lock.get(n) != v} == {}
    assert "mcap-ros2-support" not in {re.split(r"[=<>]", s)[0] for s in project["dependencies"]}
