"""Reading a rosbag2 (MCAP) bag back, with no ROS installation.

Raw CDR via `mcap` (what replay publishes), decoded messages via `rosbags` with the
schemas the bag itself carries, and the recorded topics from the MCAP summary. Topics are
asked for by recorded name or by `dsgnav.topics` name (`definitions.topic_matches`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from record_node.bag import BagError, mcap_path
from record_node.definitions import TopicRecord, channel_qos, normalize_type, topic_matches

if TYPE_CHECKING:
    from mcap.summary import Summary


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


def unreadable(path: str | Path, error: Exception) -> BagError:
    """The one line for an MCAP that mcap cannot read, saying what it is and what to do:
    a file that starts as MCAP but does not end in MCAP's closing magic was cut short (a
    killed recorder, a copy that stopped), which `dsgnav bag recover` repairs; mcap's
    own words ("unknown (opcode 98) record has length ...") say neither."""
    from record_node.writer import MCAP_MAGIC

    f = mcap_path(path)
    try:
        size = f.stat().st_size
        with open(f, "rb") as fh:
            head = fh.read(len(MCAP_MAGIC))
            fh.seek(max(0, size - len(MCAP_MAGIC)))
            tail = fh.read(len(MCAP_MAGIC))
    except OSError as e:
        return BagError(f"{path}: cannot read {f.name} ({e.strerror})")
    if head != MCAP_MAGIC:
        return BagError(f"{path}: {f.name} is not an MCAP file ({error})")
    if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC):
        return BagError(
            f"{path}: {f.name} is truncated ({size:,} bytes, no MCAP footer: a recording "
            f"killed or a copy cut short); run `dsgnav bag recover {path}`"
        )
    return BagError(
        f"{path}: {f.name} is damaged ({error}); `dsgnav bag recover {path}` keeps the "
        "records before the damage"
    )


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
        except (McapError, ValueError, EOFError) as e:
            raise unreadable(path, e) from e


def match_topics(path: str | Path, names: Iterable[str]) -> list[str]:
    """Recorded topic names matching `names` (exact, or relative as in topics.py)."""
    recorded = [t.name for t in bag_topics(path)]
    out = []
    for n in names:
        hits = [r for r in recorded if topic_matches(r, n)]
        if not hits:
            raise BagError(f"{path}: no topic {n!r} in the bag (has: {', '.join(recorded)})")
        out.extend(hits)
    return out


def read_summary(path: str | Path) -> Summary:
    """The MCAP summary of a bag (channels, schemas, statistics); BagError if it has none."""
    from mcap.exceptions import McapError

    with open(mcap_path(path), "rb") as f:
        try:
            summary = _mcap_reader(f).get_summary()
        except (McapError, ValueError, EOFError) as e:
            raise unreadable(path, e) from e
    if summary is None:
        raise BagError(f"{path}: MCAP has no summary (incomplete); run `dsgnav bag recover`")
    return summary


def bag_topics(path: str | Path) -> list[TopicRecord]:
    """Recorded topics with types, counts and offered QoS, from the MCAP summary."""
    summary = read_summary(path)
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        out.append(
            TopicRecord(
                ch.topic,
                schema.name if schema else "",
                channel_qos(ch.metadata),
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
    from mcap.exceptions import McapError

    dec = _Decoder()
    wanted = None if topics is None else match_topics(path, topics)
    with open(mcap_path(path), "rb") as f:
        try:
            for schema, channel, msg in _mcap_reader(f).iter_messages(
                topics=wanted, log_time_order=True
            ):
                dec.register(schema.name, schema.data.decode())
                yield channel.topic, msg.log_time, dec.decode(msg.data, schema.name)
        except (McapError, EOFError) as e:
            raise unreadable(path, e) from e
