"""dsgnav-record (a real process over DDS) writes rosbag2 MCAP bags any reader decodes."""

from __future__ import annotations

import contextlib
import json
import re
import signal
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from record_peer import PROFILE, expected_messages
from rosutil import TESTS, assert_plain_equal, to_plain

pytestmark = pytest.mark.ros

RECORD = Path(sys.executable).with_name("dsgnav-record")
DSGNAV = Path(sys.executable).with_name("dsgnav")


def _wait_line(proc: subprocess.Popen, prefix: str, timeout: float = 60.0) -> str:
    """Read the process's output until a line starts with `prefix`; that line."""
    seen = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            raise RuntimeError(f"{proc.args[:2]} exited:\n{''.join(seen)}")
        seen.append(line)
        if line.startswith(prefix):
            return line
    raise TimeoutError(f"no {prefix!r} from {proc.args[:2]}:\n{''.join(seen)}")


@contextlib.contextmanager
def _process(cmd: list[str], ready: str) -> Iterator[subprocess.Popen]:
    proc = subprocess.Popen(
        [str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        _wait_line(proc, ready)
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()


def recorder(out: Path, *params: str):
    """dsgnav-record via its entry point, writing the bag `out`."""
    args = [RECORD, "--ros-args", "-p", f"output:={out}"]
    for p in params:
        args += ["-p", p]
    return _process(args, "RECORDING")


def publisher(episodes: int, steps: int, rate: float, at: int | None = None):
    """The record_peer publisher process (every default-profile topic)."""
    cmd = [sys.executable, TESTS / "record_peer.py", episodes, steps, rate]
    return _process(cmd + ([at] if at else []), "READY")


def stop(proc: subprocess.Popen, sig: int) -> str:
    """Send `sig`, wait for a clean exit, return the rest of the output."""
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    return out


def decode_both(bag: Path) -> tuple[dict[str, list], dict[str, list]]:
    """Every message, per topic in bag order, decoded by rosbags and by mcap_ros2."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader

    by_rosbags: dict[str, list] = defaultdict(list)
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            by_rosbags[conn.topic].append(to_plain(reader.deserialize(raw, conn.msgtype)))
    by_mcap: dict[str, list] = defaultdict(list)
    for m in read_ros2_messages(str(next(bag.glob("*.mcap")))):
        by_mcap[m.channel.topic].append(to_plain(m.ros_msg))
    return by_rosbags, by_mcap


def assert_prefixes(bag: Path, expected: dict[str, list]) -> int:
    """Both readers agree, and each topic holds the first k published messages, no gaps."""
    by_rosbags, by_mcap = decode_both(bag)
    assert by_rosbags.keys() == by_mcap.keys()
    total = 0
    for name, sent in expected.items():
        got_r, got_m = by_rosbags.get("/" + name, []), by_mcap.get("/" + name, [])
        assert len(got_r) == len(got_m) <= len(sent), name
        for i, (r, m) in enumerate(zip(got_r, got_m, strict=True)):
            assert_plain_equal(r, m, f"/{name}[{i}] rosbags vs mcap_ros2")
            assert_plain_equal(to_plain(sent[i]), r, f"/{name}[{i}] published vs recorded")
        total += len(got_r)
    return total


EPISODES, STEPS = 2, 30


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, str]:
    """A bag of two short episodes of every default-profile topic, at 100 steps/s."""
    out = tmp_path_factory.mktemp("rec") / "bag"
    with recorder(out) as rec, publisher(EPISODES, STEPS, 100) as pub:
        _wait_line(pub, "DONE")
        time.sleep(0.5)
        log = stop(rec, signal.SIGINT)
    return out, log


def test_bag_decodes_completely_with_both_readers(recorded):
    """rosbags AnyReader and mcap_ros2 decode every message alike; counts = published."""
    bag, log = recorded
    expected = expected_messages(EPISODES, STEPS)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    assert counts == {"/" + n: len(v) for n, v in expected.items()}  # dropped = 0
    assert meta["message_count"] == sum(len(v) for v in expected.values())
    assert assert_prefixes(bag, expected) == meta["message_count"]
    assert f"{meta['message_count']} messages" in log  # the shutdown summary


def test_bag_has_the_jazzy_mcap_layout(recorded):
    """ros2 profile, ros2msg schemas with dependencies, cdr channels with QoS, zstd, rosbag2."""
    from mcap.reader import make_reader

    bag, _ = recorded
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}
        metas = {m.name: m.metadata for m in reader.iter_metadata()}
    assert "rosbag2" in metas
    inner = yaml.safe_load(metas["rosbag2"]["serialized_metadata"])
    assert inner["storage_identifier"] == "mcap" and inner["message_count"] > 0
    schemas = {s.name: s for s in summary.schemas.values()}
    assert {s.encoding for s in schemas.values()} == {"ros2msg"}
    obs = schemas["dsgnav_msgs/msg/GraphObservation"].data.decode()
    assert obs.startswith("# The graph observation")
    assert obs.count("\nMSG: std_msgs/msg/Header\n") == 1
    assert obs.count("\nMSG: builtin_interfaces/msg/Time\n") == 1
    assert (
        "=" * 80 + "\nMSG: geometry_msgs/msg/Pose\n"
        in schemas["dsgnav_msgs/msg/EpisodeInfo"].data.decode()
    )
    channels = {c.topic: c for c in summary.channels.values()}
    assert {c.message_encoding for c in channels.values()} == {"cdr"}
    info_qos = yaml.safe_load(channels["/episode/info"].metadata["offered_qos_profiles"])
    assert info_qos[0]["durability"] == "transient_local"
    assert channels["/odom"].metadata["topic_type_hash"].startswith("RIHS01_")


def test_read_episodes_groups_by_episode_and_step(recorded):
    """read_episodes yields each episode with its info and every step of each topic."""
    from dsgnav import topics as T
    from record_node.episodes import read_episodes, transitions

    bag, _ = recorded
    episodes = list(read_episodes(bag))
    assert [e.episode_id for e in episodes] == list(range(1, EPISODES + 1))
    for e in episodes:
        assert e.info is not None and int(e.info.episode_id) == e.episode_id
        assert sorted(e.by_step(T.GRAPH_OBSERVATION.name)) == list(range(STEPS))
        assert sorted(e.by_step(T.COMMAND.name)) == list(range(STEPS))
        stamps = [m.header.stamp.sec for m in e.topic(T.RGB.name)]  # no episode_id field
        assert stamps == [e.episode_id * 100_000 + s for s in range(STEPS)]
        # (observation s, command s, status s + 1): the last step has no status after it
        tr = transitions(e)
        assert [t.step for t in tr] == list(range(STEPS - 1))
        assert all(t.observation.step == t.command.step == t.status.step - 1 for t in tr)
    only = list(read_episodes(bag, topics=[T.COMMAND.name]))
    assert len(only) == EPISODES and set(only[0].messages) == {"/command", "/episode/info"}


def test_bag_info_lists_topics_counts_and_episodes(recorded):
    """`dsgnav bag info --json` reports every topic, its count and both episodes."""
    bag, _ = recorded
    r = subprocess.run(
        [DSGNAV, "bag", "info", str(bag), "--json"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout.strip().splitlines()[-1])
    expected = expected_messages(EPISODES, STEPS)
    assert {t["name"]: t["count"] for t in info["topics"]} == {
        "/" + n: len(v) for n, v in expected.items()
    }
    assert {t["type"] for t in info["topics"]} == {t.type for t in PROFILE}
    eps = info["episodes"]
    sent_info = expected["episode/info"]
    assert [e["episode_id"] for e in eps] == [1, 2]
    assert [(e["scene"], e["seed"]) for e in eps] == [(m.scene_name, m.seed) for m in sent_info]
    assert all(e["steps"] == STEPS - 1 for e in eps)  # status.step of the last step
    assert 0 < info["duration_s"] < 10
    table = subprocess.run([DSGNAV, "bag", "info", str(bag)], capture_output=True, text=True)
    assert table.returncode == 0 and "/graph_observation" in table.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stop_mid_stream_leaves_a_readable_bag(tmp_path, sig):
    """Ctrl-C / SIGTERM mid-episode: complete bag with every message received before it."""
    out = tmp_path / "bag"
    steps, at = 200, 700
    with recorder(out) as rec, publisher(1, steps, 100, at=at) as pub:
        _wait_line(pub, "AT")
        log = stop(rec, sig)
    assert (out / "metadata.yaml").is_file()
    expected = expected_messages(1, steps)
    total = assert_prefixes(out, expected)
    received = int(re.search(r"\((\d+) received before the stop", log).group(1))
    assert total == received  # every message received before the stop is in the bag
    assert at * 0.8 <= total < sum(len(v) for v in expected.values())


def test_sigkill_leaves_whole_chunks_that_recover_completes(tmp_path):
    """SIGKILL: no metadata.yaml, but `dsgnav bag recover` keeps every flushed chunk."""
    from record_node.recover import recover

    out = tmp_path / "bag"
    with recorder(out, "flush_period_s:=0.2") as rec, publisher(1, 200, 100, at=500) as pub:
        _wait_line(pub, "AT")
        time.sleep(0.6)  # > flush period: what came before is in closed chunks
        rec.kill()
        rec.wait()
    assert not (out / "metadata.yaml").exists()
    r = subprocess.run([DSGNAV, "bag", "info", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and "recover" in r.stderr and "Traceback" not in r.stderr
    kept = recover(out)
    assert kept >= 400
    assert assert_prefixes(out, expected_messages(1, 200)) == kept


def test_bag_info_rejects_what_is_not_a_bag(tmp_path):
    """A missing path, a non-MCAP file and an empty directory: one error line, exit 2."""
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    (tmp_path / "empty").mkdir()
    for target in (tmp_path / "missing", junk, tmp_path / "empty"):
        r = subprocess.run(
            [DSGNAV, "bag", "info", str(target)], capture_output=True, text=True, timeout=60
        )
        assert r.returncode == 2, target
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("dsgnav: error:"), r.stderr


def test_recorder_refuses_unknown_profile_and_existing_output(tmp_path):
    """A bad profile or an existing bag directory: an error and exit status 2, no bag."""
    r = subprocess.run(
        [RECORD, "--ros-args", "-p", f"output:={tmp_path / 'b'}", "-p", "profile:=nope"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "nope" in r.stdout + r.stderr
    assert not (tmp_path / "b").exists()
    r = subprocess.run(
        [RECORD, "--ros-args", "-p", f"output:={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "already exists" in r.stdout + r.stderr


def test_read_episodes_keeps_a_late_message_in_its_own_episode(tmp_path):
    """A command of episode 1 that the recorder got after episode 2's EpisodeInfo stays in 1."""
    from dsgnav_msgs.msg import DiscreteCommand, EpisodeInfo
    from rclpy.serialization import serialize_message

    from dsgnav import topics as T
    from record_node.definitions import qos_profiles
    from record_node.episodes import read_episodes
    from record_node.writer import BagWriter

    w = BagWriter(tmp_path / "bag")
    for t in (T.EPISODE_INFO, T.COMMAND):
        w.add_topic(t.name, t.type, qos_profiles(t.qos))
    clock = iter(range(1, 100))
    w.write(T.EPISODE_INFO.name, serialize_message(EpisodeInfo(episode_id=1)), next(clock))
    w.write(T.COMMAND.name, serialize_message(DiscreteCommand(episode_id=1, step=0)), next(clock))
    w.write(T.EPISODE_INFO.name, serialize_message(EpisodeInfo(episode_id=2)), next(clock))
    w.write(T.COMMAND.name, serialize_message(DiscreteCommand(episode_id=1, step=1)), next(clock))
    w.write(T.COMMAND.name, serialize_message(DiscreteCommand(episode_id=2, step=0)), next(clock))
    w.close()
    eps = list(read_episodes(tmp_path / "bag"))
    assert [e.episode_id for e in eps] == [1, 2]
    assert sorted(eps[0].by_step(T.COMMAND.name)) == [0, 1]
    assert sorted(eps[1].by_step(T.COMMAND.name)) == [0]


def test_recorded_names_match_topics_with_or_without_namespace():
    """One rule between a recorded name and a topics.py name: namespace and '/' optional."""
    from dsgnav import topics as T
    from record_node.definitions import find_topic, topic_matches

    assert topic_matches("/odom", "odom") and topic_matches("/robot1/odom", "odom")
    assert topic_matches("/robot1/odom", "/odom") and topic_matches("/robot1/odom", "robot1/odom")
    assert not topic_matches("/robot1/wheel_odom", "odom")
    assert not topic_matches("/odom", "robot1/odom")
    assert find_topic("/robot1/odom") is T.ODOM
    assert find_topic("/robot1/hydra/backend/dsg") is T.HYDRA_DSG
    assert find_topic("/robot1/unknown") is None


def test_chunks_are_zstd_at_rosbag2s_level(tmp_path):
    """Chunks are zstd at level 1 (rosbag2's mcap default), and read back whole."""
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    from record_node.reader import read_raw
    from record_node.writer import ZSTD_LEVEL, BagWriter

    assert ZSTD_LEVEL == 1
    w = BagWriter(tmp_path / "bag", chunk_size=4096)
    w.add_topic("/x", "std_msgs/msg/String", [])
    datas = [b"\x00\x01\x00\x00" + bytes([k % 251]) * (k % 300 + 8) for k in range(200)]
    for k, d in enumerate(datas):
        w.write("/x", d, k + 1)
    w.close()
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) > 1 and all(c.compression == "zstd" for c in chunks)
    for c in chunks:
        raw = zstandard.ZstdDecompressor().decompress(c.data, max_output_size=c.uncompressed_size)
        assert zstandard.compress(raw, ZSTD_LEVEL) == c.data
    assert [m.data for m in read_raw(tmp_path / "bag")] == datas


# Run in a fresh interpreter (`python -c`): malloc one block of SIZE bytes and free it,
# with or without `keep_freed_memory()` first; glibc's mallinfo2 says whether the block was
# mmapped and how much the heap held while it lived and after it was freed.
_MALLOC_PROBE = """
import ctypes, json, sys

from record_node.node import keep_freed_memory


class Mallinfo2(ctypes.Structure):
    _fields_ = [(f, ctypes.c_size_t) for f in ("arena", "ordblks", "smblks", "hblks",
        "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]


libc = ctypes.CDLL(None)
libc.mallinfo2.restype = Mallinfo2
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]
kept = keep_freed_memory() if sys.argv[1] == "keep" else None
size = int(sys.argv[2])
before = libc.mallinfo2()
block = libc.malloc(size)
held = libc.mallinfo2()
libc.free(block)
after = libc.mallinfo2()
print(json.dumps({"kept": kept, "mmapped": held.hblks - before.hblks,
    "heap_in_use": held.uordblks - before.uordblks, "heap_held": held.arena,
    "heap_after_free": after.arena}))
"""


def _malloc_probe(mode: str, size: int) -> dict:
    r = subprocess.run(
        [sys.executable, "-c", _MALLOC_PROBE, mode, str(size)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_recorder_keeps_freed_memory():
    """On glibc, after `keep_freed_memory()` a block of two chunks' size (what the bag
    writer allocates per chunk: the joined records of a chunk that overshot its size, its
    compressed copy) comes from the heap and stays there once freed; without the call
    glibc maps such a block afresh and unmaps it on free (the probe must see that too)."""
    import platform

    from record_node.writer import DEFAULT_CHUNK_SIZE

    libc, version = platform.libc_ver()
    if libc != "glibc" or tuple(map(int, version.split(".")[:2])) < (2, 33):
        pytest.skip("not glibc 2.33 or later (mallinfo2)")
    size = 2 * DEFAULT_CHUNK_SIZE
    default = _malloc_probe("default", size)
    assert default["mmapped"] == 1, default  # else the probe cannot tell the two apart
    kept = _malloc_probe("keep", size)
    assert kept["kept"] is True, kept
    # from the heap (its in-use bytes grew by the block; the arena may have had some of it
    # free already, so its growth can be less), and not trimmed back to the OS once freed
    assert kept["mmapped"] == 0 and kept["heap_in_use"] >= size, kept
    assert kept["heap_after_free"] == kept["heap_held"] >= size, kept


def test_write_batch_writes_the_same_file_as_write(tmp_path):
    """The recorder's writer thread appends each batch with `BagWriter.write_batch` (one
    loop, the open chunk's state in locals): byte for byte the bag of `write`, message by
    message, across chunks closed by size and by `flush`, with and without publish times."""
    from record_node.writer import BagWriter

    topics = {"/odom": 700, "/camera/color/image_raw": 57_700, "/episode/status": 130}
    batches, t = [], 10**18
    for i in range(120):
        batch = []
        for k, (name, size) in enumerate(topics.items()):
            t += 1 + (i * 7 + k) % 13
            batch.append((name, bytes([i % 251]) * size, t, t - 5 if i % 3 else 0))
        batches.append(batch)
    files = []
    for mode in ("write", "write_batch"):
        bag = BagWriter(tmp_path / mode / "bag", chunk_size=200_000)
        for name in topics:
            bag.add_topic(name, "std_msgs/msg/String", [])
        for i, batch in enumerate(batches):
            if mode == "write":
                for item in batch:
                    bag.write(*item)
            else:
                bag.write_batch(batch)
            if i % 25 == 24:
                bag.flush()
        bag.close()
        files.append(
            ((tmp_path / mode / "bag" / "bag_0.mcap").read_bytes(), bag.metadata()["message_count"])
        )
    assert files[0] == files[1] and files[0][1] == 3 * 120
