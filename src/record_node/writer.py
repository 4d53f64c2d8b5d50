"""Writing a rosbag2 (MCAP, Jazzy layout) bag: `BagWriter`.

As `ros2 bag record -s mcap` writes it: profile `ros2`, one `ros2msg` schema per type,
`cdr` channels carrying `offered_qos_profiles` and the type hash, zstd-compressed chunks
(level 1, as rosbag2's), the `rosbag2` metadata record at the end, then metadata.yaml.

Writing is incremental: each chunk is written to the file as soon as it is full (or when
`flush()` forces it), so a recorder that is killed outright (SIGKILL) leaves every
completed chunk on disk; `record_node.recover` turns such a truncated file back into a
complete bag.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from record_node.bag import BagError, write_metadata_yaml
from record_node.definitions import (
    TopicRecord,
    channel_metadata,
    message_definition,
    normalize_type,
    type_hash,
)

ROSBAG2_VERSION = 9  # Jazzy
ROS_DISTRO = "jazzy"
DEFAULT_CHUNK_SIZE = 1 << 20  # bytes of uncompressed messages per chunk (as rosbag2's mcap)
# rosbag2's mcap writer compresses at mcap's CompressionLevel::Default, zstd level 1 (the
# python mcap writer's zstandard.compress defaults to 3: a third more CPU per chunk for
# bags about 6% smaller, on a recorder that shares two cores with the loop it records)
ZSTD_LEVEL = 1


class _ZstdAtLevel:
    """Stands in for the `zstandard` module in `mcap.writer`, which calls only
    `zstandard.compress(data)`: the same call at `ZSTD_LEVEL`."""

    def __init__(self, module, level: int) -> None:
        self.module, self.level = module, level

    def compress(self, data: bytes) -> bytes:
        return self.module.compress(data, self.level)

    def __getattr__(self, name: str):
        return getattr(self.module, name)


def _zstd_level() -> None:
    """Make mcap's writer compress chunks at ZSTD_LEVEL (once per process)."""
    import mcap.writer

    z = getattr(mcap.writer, "zstandard", None)
    if z is not None and not isinstance(z, _ZstdAtLevel):
        mcap.writer.zstandard = _ZstdAtLevel(z, ZSTD_LEVEL)


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish
_MESSAGE_OPCODE = 0x05
_MESSAGE_FIELDS = 22  # bytes of a Message record's fields before its data


class _ChunkBuilder:
    """Stands in for `mcap._chunk_builder.ChunkBuilder` in `mcap.writer.Writer`: the same
    records and message indices, but a message is one packed header and its data appended
    to a list, joined once when the chunk ends, rather than seven small writes (and a
    seek back) into a growing BytesIO: about a fifth of the bag writer's CPU."""

    def __init__(self) -> None:
        from mcap.records import MessageIndex

        self._index_type = MessageIndex
        self.message_indices: dict[int, Any] = {}
        self.reset()

    @property
    def count(self) -> int:
        """Bytes of records in the chunk so far."""
        return self._count

    def end(self) -> bytes:
        """The chunk's records; the builder starts over (its indices stay until reset)."""
        data = b"".join(self._parts)
        self._parts, self._count = [], 0
        return data

    def _add_record(self, record: Any) -> None:
        from mcap.data_stream import RecordBuilder

        rb = RecordBuilder()
        record.write(rb)
        data = rb.end()
        self._parts.append(data)
        self._count += len(data)

    def add_channel(self, channel: Any) -> None:
        self._add_record(channel)

    def add_schema(self, schema: Any) -> None:
        self._add_record(schema)

    def add_message(self, message: Any) -> None:
        self.add(
            message.channel_id,
            message.sequence,
            message.log_time,
            message.publish_time,
            message.data,
        )

    def add(
        self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes
    ) -> None:
        """`add_message` of a Message of these fields, without building the Message."""
        if self.num_messages == 0:
            self.message_start_time = log_time
        else:
            self.message_start_time = min(self.message_start_time, log_time)
        self.message_end_time = max(self.message_end_time, log_time)
        index = self.message_indices.get(channel_id)
        if index is None:
            index = self.message_indices[channel_id] = self._index_type(
                channel_id=channel_id, records=[]
            )
        index.records.append((log_time, self._count))
        self.num_messages += 1
        self._parts.append(
            _MESSAGE_HEAD.pack(
                _MESSAGE_OPCODE,
                _MESSAGE_FIELDS + len(data),
                channel_id,
                sequence,
                log_time,
                publish_time,
            )
        )
        self._parts.append(data)
        self._count += 9 + _MESSAGE_FIELDS + len(data)

    def reset(self) -> None:
        self.message_end_time = 0
        self.message_start_time = 0
        self.message_indices.clear()
        self._parts: list[bytes] = []
        self._count = 0
        self.num_messages = 0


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

        _zstd_level()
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
        self._builder: _ChunkBuilder | None = None
        if getattr(self._writer, "_Writer__chunk_builder", None) is not None:
            self._builder = _ChunkBuilder()
            self._writer._Writer__chunk_builder = self._builder  # mcap has no option for it
        self._stats = getattr(self._writer, "_Writer__statistics", None)
        self._finalize = getattr(self._writer, "_Writer__finalize_chunk", None)
        self._chunk_size = chunk_size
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
        cid = self._writer.register_channel(
            topic=name,
            message_encoding="cdr",
            schema_id=self._schemas[t],
            metadata=channel_metadata(t, qos),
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

    def write_batch(self, items: Iterable[tuple[str, bytes, int, int]]) -> None:
        """`write(name, data, log_time, publish_time)` of each item, in one loop that does
        mcap's `Writer.add_message` bookkeeping itself (its statistics, the chunk, closing a
        full chunk): the same file, for about half the Python per message of the
        recorder's writer thread."""
        stats, builder, finalize = self._stats, self._builder, self._finalize
        if stats is None or builder is None or finalize is None:  # another mcap: its API
            for item in items:
                self.write(*item)
            return
        topics, counts, chunk_size = self.topics, stats.channel_message_counts, self._chunk_size
        add = builder.add
        n = 0
        for name, data, log_time, publish_time in items:
            rec = topics[name]
            if stats.message_count == 0:
                stats.message_start_time = log_time
            elif log_time < stats.message_start_time:
                stats.message_start_time = log_time
            if log_time > stats.message_end_time:
                stats.message_end_time = log_time
            cid = rec.channel_id
            counts[cid] += 1
            stats.message_count += 1
            add(cid, rec.count, log_time, publish_time or log_time, data)
            if builder.count > chunk_size:
                finalize()
            rec.count += 1
            if self.start_ns is None or log_time < self.start_ns:
                self.start_ns = log_time
            if self.end_ns is None or log_time > self.end_ns:
                self.end_ns = log_time
            n += 1
        self._written += n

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
