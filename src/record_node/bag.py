"""rosbag2 (MCAP, Jazzy layout) writing and reading: the storage of the recording layer.

A bag is a directory holding `metadata.yaml` and one `<name>_0.mcap`, laid out as Jazzy's
`ros2 bag record -s mcap` writes it: profile `ros2`, one `ros2msg` schema per type whose
text is the full .msg definition with every dependency appended (so any reader can build
a decoder without our packages), `cdr` channels carrying `offered_qos_profiles` and the
type hash, zstd-compressed chunks, and the `rosbag2` metadata record at the end.

Writing is incremental: each chunk is written to the file as soon as it is full (or when
`flush()` forces it), so a recorder that is killed outright (SIGKILL) leaves every
completed chunk on disk; `recover()` turns such a truncated file back into a complete bag.

Reading needs no ROS installation: raw CDR via `mcap`, decoded messages via `rosbags`
(schemas come from the bag itself). `read_episodes` groups a recording by episode for
offline training. This module never imports rclpy.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import yaml

from dsgnav import topics as T

METADATA_FILE = "metadata.yaml"
ROSBAG2_VERSION = 9  # Jazzy
ROS_DISTRO = "jazzy"
DEFAULT_CHUNK_SIZE = 1 << 20  # bytes of uncompressed messages per chunk (as rosbag2's mcap)
DELIMITER = "=" * 80

_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}
# rosbag2 writes "infinite" durations as this (sec, nsec) pair
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


class BagError(ValueError):
    """Not a readable bag: the message is one line naming the path and the problem."""


# ---- message definitions ---------------------------------------------------------------


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            dirs.append(Path(p) / "share")
    return dirs


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, kind, name = normalize_type(type_name).split("/")
    for share in _share_dirs():
        f = share / pkg / kind / f"{name}{suffix}"
        if f.is_file():
            return f
    raise BagError(f"{type_name}: no {suffix} definition found under {_share_dirs()[0]}")


def normalize_type(type_name: str) -> str:
    """`pkg/Type` or `pkg/msg/Type` -> `pkg/msg/Type` (the rosbag2 spelling)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3:
        return type_name
    raise BagError(f"{type_name}: not a ROS type name (expected pkg/msg/Type)")


def _dependencies(pkg: str, text: str) -> list[str]:
    """Field types of a .msg text that are messages, as `pkg/msg/Type`, in field order."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tok = line.split()[0]
        if "=" in line.split(None, 1)[-1] and tok in _PRIMITIVES:
            continue  # constant
        base = re.sub(r"\[.*\]$", "", tok).split("<=")[0]
        if base in _PRIMITIVES:
            continue
        out.append(normalize_type(base if "/" in base else f"{pkg}/{base}"))
    return out


@cache
def message_definition(type_name: str) -> str:
    """The full `ros2msg` text of a type: its .msg, then each dependency once, depth first."""
    root = normalize_type(type_name)
    seen: set[str] = set()
    parts: list[str] = []

    def visit(t: str) -> None:
        seen.add(t)
        text = _interface_file(t, ".msg").read_text()
        if t != root:
            parts.append(f"{DELIMITER}\nMSG: {t}\n{text.rstrip()}")
        else:
            parts.insert(0, text.rstrip())
        for dep in _dependencies(t.split("/")[0], text):
            if dep not in seen:
                visit(dep)

    visit(root)
    return "\n".join(parts) + "\n"


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash (as Jazzy advertises it), or '' if not installed."""
    t = normalize_type(type_name)
    try:
        data = json.loads(_interface_file(t, ".json").read_text())
    except (BagError, ValueError):
        return ""
    for h in data.get("type_hashes", []):
        if h.get("type_name") == t:
            return h.get("hash_string", "")
    return ""


def qos_profiles(spec: T.QosSpec) -> list[dict[str, Any]]:
    """rosbag2 v9 `offered_qos_profiles` for a QoS spec (one publisher)."""
    return [
        {
            "history": "keep_last",
            "depth": spec.depth,
            "reliability": "reliable" if spec.reliable else "best_effort",
            "durability": "transient_local" if spec.transient_local else "volatile",
            "deadline": dict(_INFINITE),
            "lifespan": dict(_INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE),
            "avoid_ros_namespace_conventions": False,
        }
    ]


def find_topic(name: str) -> T.Topic | None:
    """The topics.py entry for a recorded (possibly namespaced, absolute) topic name."""
    bare = name.lstrip("/")
    for t in T.ALL_TOPICS:
        tn = t.name.lstrip("/")
        if t.kind == "topic" and (bare == tn or bare.endswith("/" + tn)):
            return t
    return None


def spec_from_profiles(profiles: list[dict[str, Any]] | None) -> T.QosSpec | None:
    """A QosSpec back from recorded offered QoS profiles (the first publisher's)."""
    if not profiles:
        return None
    p = profiles[0]
    return T.QosSpec(
        "recorded",
        depth=max(1, int(p.get("depth", 10) or 10)),
        reliable=str(p.get("reliability", "reliable")) in ("reliable", "1"),
        transient_local=str(p.get("durability", "")) in ("transient_local", "1"),
    )


# ---- writing ---------------------------------------------------------------------------


@dataclass
class TopicRecord:
    """One recorded topic: what metadata.yaml and `bag info` say about it."""

    name: str
    type: str
    qos: list[dict[str, Any]]
    count: int = 0
    channel_id: int = 0


class BagWriter:
    """Writes one rosbag2 directory incrementally; `close()` completes it.

    Not thread-safe: one thread writes. Every full chunk goes to the OS at once.
    """

    def __init__(
        self,
        path: str | Path,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "zstd",
        mcap_name: str | None = None,
    ):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: already exists (one bag per run)")
        self.path.mkdir(parents=True)
        self.mcap_name = mcap_name or f"{self.path.name}_0.mcap"
        self._file = open(self.path / self.mcap_name, "wb")  # noqa: SIM115 (closed in close)
        comp = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }[compression]
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp)
        from dsgnav import __version__ as ver

        self._writer.start(profile="ros2", library=f"dsgnav {ver} (rosbag2 mcap layout)")
        self.topics: dict[str, TopicRecord] = {}
        self._schemas: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self._closed = False
        self._written = 0

    def add_topic(self, name: str, type_name: str, qos: list[dict[str, Any]]) -> int:
        """Register a topic (once); returns its channel id."""
        if name in self.topics:
            return self.topics[name].channel_id
        t = normalize_type(type_name)
        if t not in self._schemas:
            self._schemas[t] = self._writer.register_schema(
                name=t, encoding="ros2msg", data=message_definition(t).encode()
            )
        meta = {"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False).strip()}
        h = type_hash(t)
        if h:
            meta["topic_type_hash"] = h
        cid = self._writer.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[t], metadata=meta
        )
        self.topics[name] = TopicRecord(name, t, qos, channel_id=cid)
        return cid

    def write(self, name: str, data: bytes, log_time: int, publish_time: int = 0) -> None:
        """Append one serialized (CDR) message of a registered topic."""
        rec = self.topics[name]
        self._writer.add_message(
            rec.channel_id,
            log_time=log_time,
            data=data,
            publish_time=publish_time or log_time,
            sequence=rec.count,
        )
        rec.count += 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)
        self._written += 1

    def flush(self) -> None:
        """Close the open chunk (if any) and hand everything to the OS (survives SIGKILL)."""
        if self._written:
            finalize = getattr(self._writer, "_Writer__finalize_chunk", None)
            if finalize is not None:  # mcap has no public "close this chunk" call
                finalize()
            self._written = 0
        self._file.flush()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def metadata(self) -> dict[str, Any]:
        """The `rosbag2_bagfile_information` mapping of metadata.yaml."""
        start = self.start_ns or 0
        duration = (self.end_ns - start) if self.end_ns is not None else 0
        return {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos,
                        "type_description_hash": type_hash(t.type),
                    },
                    "message_count": t.count,
                }
                for t in self.topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.mcap_name],
            "files": [
                {
                    "path": self.mcap_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": self.message_count,
                }
            ],
            "custom_data": None,
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> None:
        """Write the rosbag2 metadata record, the MCAP summary and metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        info = self.metadata()
        self._writer.add_metadata(
            "rosbag2",
            {
                "serialized_metadata": yaml.safe_dump(info, sort_keys=False),
                "ROS_DISTRO": ROS_DISTRO,
            },
        )
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        write_metadata_yaml(self.path, info)


def write_metadata_yaml(path: Path, info: dict[str, Any]) -> None:
    """metadata.yaml, written atomically (a reader never sees half a file)."""
    tmp = path / (METADATA_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    tmp.replace(path / METADATA_FILE)


# ---- reading ---------------------------------------------------------------------------


def mcap_path(path: str | Path) -> Path:
    """The .mcap file of a bag directory (or the file itself); BagError if there is none."""
    p = Path(path)
    if p.is_file():
        if p.suffix != ".mcap":
            raise BagError(f"{p}: not a bag (expected a rosbag2 directory or an .mcap file)")
        return p
    if not p.is_dir():
        raise BagError(f"{p}: no such bag")
    meta = p / METADATA_FILE
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            rel = info["relative_file_paths"]
        except (yaml.YAMLError, KeyError, TypeError) as e:
            raise BagError(f"{meta}: not a rosbag2 metadata file") from e
        if info.get("storage_identifier") != "mcap":
            raise BagError(f"{p}: storage {info.get('storage_identifier')!r} is not mcap")
        f = p / rel[0]
        if not f.is_file():
            raise BagError(f"{p}: {rel[0]} listed in metadata.yaml is missing")
        return f
    files = sorted(p.glob("*.mcap"))
    if not files:
        raise BagError(f"{p}: not a bag (no metadata.yaml, no .mcap file)")
    raise BagError(
        f"{p}: no metadata.yaml (recorder killed?); run `dsgnav bag recover {p}` to complete it"
    )


@dataclass(frozen=True)
class RawMessage:
    """One recorded message as stored: CDR bytes and its times (ns since the epoch)."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes


def _mcap_reader(f):
    from mcap.reader import make_reader

    return make_reader(f)


def read_raw(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Every message of a bag in log-time order, undecoded (what replay publishes)."""
    from mcap.exceptions import McapError

    wanted = None if topics is None else match_topics(path, topics)
    with open(mcap_path(path), "rb") as f:
        try:
            for schema, channel, msg in _mcap_reader(f).iter_messages(
                topics=wanted, log_time_order=True
            ):
                yield RawMessage(
                    channel.topic,
                    schema.name if schema else "",
                    msg.log_time,
                    msg.publish_time,
                    msg.data,
                )
        except McapError as e:
            raise BagError(f"{path}: unreadable MCAP ({e})") from e


def match_topics(path: str | Path, names: Iterable[str]) -> list[str]:
    """Recorded topic names matching `names` (exact, or relative as in topics.py)."""
    recorded = [t.name for t in bag_topics(path)]
    out = []
    for n in names:
        hits = [
            r
            for r in recorded
            if r == n or r.lstrip("/") == n.lstrip("/") or r.endswith("/" + n.lstrip("/"))
        ]
        if not hits:
            raise BagError(f"{path}: no topic {n!r} in the bag (has: {', '.join(recorded)})")
        out.extend(hits)
    return out


def bag_topics(path: str | Path) -> list[TopicRecord]:
    """Recorded topics with types, counts and offered QoS, from the MCAP summary."""
    from mcap.exceptions import McapError

    with open(mcap_path(path), "rb") as f:
        try:
            summary = _mcap_reader(f).get_summary()
        except (McapError, ValueError, EOFError) as e:
            raise BagError(f"{path}: unreadable MCAP ({e})") from e
    if summary is None:
        raise BagError(f"{path}: MCAP has no summary (incomplete); run `dsgnav bag recover`")
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]") or []
        out.append(
            TopicRecord(
                ch.topic,
                schema.name if schema else "",
                qos,
                count=int(counts.get(cid, 0)),
                channel_id=cid,
            )
        )
    return out


class _Decoder:
    """Decodes CDR with the bag's own ros2msg schemas (rosbags; no ROS install needed)."""

    def __init__(self):
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.EMPTY)
        self._known: set[str] = set()

    def register(self, type_name: str, schema_text: str) -> None:
        if type_name in self._known:
            return
        from rosbags.typesys import get_types_from_msg

        types: dict[str, Any] = {}
        name = type_name
        for i, part in enumerate(re.split(r"^={3,}$", schema_text, flags=re.MULTILINE)):
            body = part.strip("\n")
            m = re.match(r"^MSG:\s+(\S+)\s*$", body.lstrip("\n"), flags=re.MULTILINE)
            if i > 0 and m:
                name = normalize_type(m.group(1))
                body = body.lstrip("\n")[m.end() :]
            types.update(get_types_from_msg(body, name))
        self.store.register(types)
        self._known.add(type_name)

    def decode(self, data: bytes, type_name: str) -> Any:
        from rosbags.serde import SerdeError

        try:
            return self.store.deserialize_cdr(data, type_name)
        except SerdeError:
            # bytes from `rclpy.serialization.serialize_message` published raw carry Fast
            # CDR's estimated size: trailing bytes past the last field. Decode the fields.
            if len(data) < 4 or bytes(data[:2]) != b"\x00\x01":
                raise
            msgdef = self.store.get_msgdef(type_name)
            return msgdef.deserialize_cdr_le(data[4:], 0, msgdef.cls, self.store)[0]


def read_messages(
    path: str | Path, topics: Iterable[str] | None = None
) -> Iterator[tuple[str, int, Any]]:
    """(topic, log_time ns, decoded message) in log-time order; arrays are numpy."""
    dec = _Decoder()
    wanted = None if topics is None else match_topics(path, topics)
    with open(mcap_path(path), "rb") as f:
        for schema, channel, msg in _mcap_reader(f).iter_messages(
            topics=wanted, log_time_order=True
        ):
            dec.register(schema.name, schema.data.decode())
            yield channel.topic, msg.log_time, dec.decode(msg.data, schema.name)


# ---- episodes --------------------------------------------------------------------------


@dataclass
class EpisodeSummary:
    """What `bag info` says about one episode."""

    episode_id: int
    scene: str = ""
    seed: int = 0
    steps: int = 0
    targets_found: int = 0
    targets_total: int = 0
    episode_return: float = 0.0
    done: bool = False


@dataclass
class BagInfo:
    """Topics, counts, duration and episodes of a bag (`dsgnav bag info`)."""

    path: str
    topics: list[TopicRecord]
    start_ns: int
    end_ns: int
    size_bytes: int
    episodes: list[EpisodeSummary]

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)

    def to_json(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "size_bytes": self.size_bytes,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_s,
            "message_count": self.message_count,
            "topics": [{"name": t.name, "type": t.type, "count": t.count} for t in self.topics],
            "episodes": [dataclasses.asdict(e) for e in self.episodes],
        }


def _episode_topics(recorded: list[TopicRecord]) -> list[str]:
    want = {T.EPISODE_INFO.type, T.EPISODE_STATUS.type}
    return [t.name for t in recorded if t.type in want]


def bag_info(path: str | Path) -> BagInfo:
    """Summarise a bag; episodes come from its EpisodeInfo / EpisodeStatus messages."""
    from mcap.exceptions import McapError

    f = mcap_path(path)
    recorded = bag_topics(path)
    with open(f, "rb") as fh:
        try:
            stats = _mcap_reader(fh).get_summary().statistics
        except McapError as e:
            raise BagError(f"{path}: unreadable MCAP ({e})") from e
    eps: dict[int, EpisodeSummary] = {}
    ep_topics = _episode_topics(recorded)
    if ep_topics:
        for _, _, m in read_messages(path, ep_topics):
            e = eps.setdefault(int(m.episode_id), EpisodeSummary(int(m.episode_id)))
            if hasattr(m, "scene_name"):  # EpisodeInfo
                e.scene, e.seed = m.scene_name, int(m.seed)
            else:  # EpisodeStatus
                e.steps = max(e.steps, int(m.step))
                e.targets_found, e.targets_total = int(m.targets_found), int(m.targets_total)
                e.episode_return, e.done = float(m.episode_return), e.done or bool(m.done)
    return BagInfo(
        str(path),
        recorded,
        int(stats.message_start_time if stats else 0),
        int(stats.message_end_time if stats else 0),
        f.stat().st_size,
        [eps[k] for k in sorted(eps)],
    )


@dataclass
class Episode:
    """One episode of a recording, decoded: messages per topic, in log-time order.

    Messages that carry `episode_id` (our types) go to that episode; the others (odometry,
    images, IMU, markers) to the episode whose EpisodeInfo came last before them.
    """

    episode_id: int
    info: Any | None = None  # decoded EpisodeInfo
    messages: dict[str, list[Any]] = field(default_factory=dict)
    log_times: dict[str, list[int]] = field(default_factory=dict)

    def topic(self, name: str) -> list[Any]:
        """Messages of a topic (recorded name, or relative name as in topics.py)."""
        for k, v in self.messages.items():
            if k == name or k.lstrip("/") == name.lstrip("/") or k.endswith("/" + name):
                return v
        return []

    def by_step(self, name: str) -> dict[int, Any]:
        """Messages of a topic with a `step` field, keyed by step index (last one wins)."""
        return {int(m.step): m for m in self.topic(name)}


@dataclass(frozen=True)
class Transition:
    """One step of an episode for offline learning: what the policy saw, what it did, and
    what came of it (the EpisodeStatus published after that action: reward, done)."""

    step: int
    observation: Any  # GraphObservation of step `step`
    command: Any  # DiscreteCommand answering it
    status: Any  # EpisodeStatus with step == step + 1


def transitions(
    episode: Episode,
    observation: str = T.GRAPH_OBSERVATION.name,
    command: str = T.COMMAND.name,
    status: str = T.EPISODE_STATUS.name,
) -> list[Transition]:
    """The episode's complete (observation, command, status) triples, in step order; a step
    missing any of the three (the recording stopped) ends the list."""
    obs, cmd, st = episode.by_step(observation), episode.by_step(command), episode.by_step(status)
    out = []
    for s in sorted(obs):
        if s not in cmd or s + 1 not in st:
            break
        out.append(Transition(s, obs[s], cmd[s], st[s + 1]))
    return out


def read_episodes(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[Episode]:
    """Decode a bag and yield it episode by episode, in episode-id order (offline training).

    A message that carries `episode_id` joins that episode wherever it arrived (the
    recorder may receive an episode's last command after the next EpisodeInfo); the others
    (odometry, images, IMU, markers, DSG snapshots) join the episode whose EpisodeInfo
    arrived last before them. The selected topics are decoded before the first yield.
    """
    info_type = T.EPISODE_INFO.type
    names = None if topics is None else list(topics)
    if names is not None:  # always bring the episode boundaries along
        names += [t.name for t in bag_topics(path) if t.type == info_type]
    episodes: dict[int, Episode] = {}
    current: Episode | None = None
    for topic, t, msg in read_messages(path, None if names is None else sorted(set(names))):
        eid = getattr(msg, "episode_id", None)
        if eid is None:
            ep = current
            if ep is None:
                continue  # before any episode
        else:
            ep = episodes.setdefault(int(eid), Episode(int(eid)))
            if type(msg).__msgtype__ == info_type:
                ep.info = msg
                current = ep
        ep.messages.setdefault(topic, []).append(msg)
        ep.log_times.setdefault(topic, []).append(t)
    for eid in sorted(episodes):
        yield episodes[eid]


# ---- recovery of a killed recording ----------------------------------------------------


def recover(path: str | Path) -> int:
    """Complete a bag whose recorder was killed: keep every whole chunk, rewrite the MCAP
    with its summary and write metadata.yaml. Returns the number of messages kept."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    p = Path(path)
    files = sorted(p.glob("*.mcap")) if p.is_dir() else []
    if not files:
        raise BagError(f"{p}: not a bag directory with an .mcap file")
    src = files[0]
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    with open(src, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
        except (McapError, EOFError, ValueError, KeyError, OSError):
            pass  # truncated: keep what came before the cut
    tmp = p.parent / f".{p.name}.recover"
    w = BagWriter(tmp, mcap_name=src.name)
    for ch in channels.values():
        sc = schemas[ch.schema_id]
        qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]") or []
        w.add_topic(ch.topic, sc.name, qos)
    messages.sort(key=lambda m: m.log_time)
    for m in messages:
        w.write(channels[m.channel_id].topic, m.data, m.log_time, m.publish_time)
    w.close()
    (tmp / w.mcap_name).replace(src)
    (tmp / METADATA_FILE).replace(p / METADATA_FILE)
    for leftover in tmp.iterdir():
        leftover.unlink()
    tmp.rmdir()
    return len(messages)


def default_bag_name() -> str:
    """rosbag2's default name: rosbag2_YYYY_MM_DD-HH_MM_SS."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
