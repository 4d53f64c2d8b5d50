"""Writing a rosbag2 (MCAP, Jazzy layout) bag: `BagWriter`.

As `ros2 bag record -s mcap` writes it: profile `ros2`, one `ros2msg` schema per type,
`cdr` channels carrying `offered_qos_profiles` and the type hash, zstd-compressed chunks
(level 1, as rosbag2's), the `rosbag2` metadata record at the end, then metadata.yaml.

Writing is incremental: each chunk is written to the file as soon as it is full (or when
`flush()` forces it), so a recorder that is killed outright (SIGKILL) leaves every
completed chunk on disk; `record_node.recover` turns such a truncated file back into a
complete bag.

The file is laid out here at mcap's records level (the `mcap.records` dataclasses
written through `mcap.data_stream.RecordBuilder`), not by `mcap.writer.Writer`, which
compresses at zstd's level 3 with no option for another and copies each message into its
chunk through seven small writes and a seek back. Here a chunk's Message records are packed
as the MCAP spec lays them out and joined once when the chunk ends, and zstd is called at
rosbag2's level; the records, their order and the summary are those `mcap.writer.Writer`
writes (tests/test_record_writer.py compares the two byte for byte). Nothing of mcap is
patched or reached into, so another mcap in the same process writes as it always does.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import yaml
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding

from dsgnav.files import OutputPathError, create_new_dir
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
# rosbag2's mcap writer compresses at mcap's CompressionLevel::Default, zstd level 1
# (level 3, zstandard's default, costs a third more CPU per chunk for bags about 6% smaller,
# on a recorder that shares two cores with the loop it records)
ZSTD_LEVEL = 1
COMPRESSIONS = ("zstd", "lz4", "none")

MCAP_MAGIC = b"\x89MCAP0\r\n"  # the MCAP spec's magic, at both ends of the file
# A Message record: opcode, record length, then channel id, sequence, log time, publish
# time, data (the MCAP spec's layout, which `mcap.records.Message.write` writes too)
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE = int(Opcode.MESSAGE)
_MESSAGE_FIELDS = _MESSAGE_HEAD.size - 9  # bytes of a Message's fields before its data


def _compressor(compression: str) -> tuple[str, Callable[[bytes], bytes]]:
    """The Chunk record's compression name and the function that compresses a chunk."""
    if compression == "zstd":
        import zstandard

        # one compressor per writer (its context reused chunk after chunk); a frame is the
        # same bytes as `zstandard.compress(data, ZSTD_LEVEL)`
        return "zstd", zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress
    if compression == "lz4":
        import lz4.frame

        return "lz4", lz4.frame.compress
    if compression == "none":
        return "", lambda records: records
    raise BagError(f"compression {compression!r}: expected one of {', '.join(COMPRESSIONS)}")


def _record(record: McapRecord) -> bytes:
    """One record's bytes, as mcap serialises it."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class _OpenChunk:
    """The chunk being filled: its records (a list joined once when it ends), their size,
    the log times it spans and, per channel, each message's (log time, offset)."""

    __slots__ = ("parts", "size", "start", "end", "messages", "index")

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.index: dict[int, list[tuple[int, int]]] = {}
        self.reset()

    def reset(self) -> None:
        """Empty (in place: the lists stay the same objects)."""
        self.parts.clear()
        self.index.clear()
        self.size = self.start = self.end = self.messages = 0

    def add(self, record: bytes) -> None:
        """A non-message record (schema, channel): it goes with the chunk's messages."""
        self.parts.append(record)
        self.size += len(record)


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
        from dsgnav import __version__ as ver

        self._compression, self._compress = _compressor(compression)
        self.path = Path(path)
        try:  # an exclusive mkdir: of two recorders given one path, exactly one writes it
            create_new_dir(self.path, what="bag")
        except OutputPathError as e:
            raise BagError(str(e)) from e  # exists already (one bag per run), or cannot be made
        self.mcap_name = mcap_name or f"{self.path.name}_0.mcap"
        self._file = open(self.path / self.mcap_name, "wb")  # noqa: SIM115 (closed in close)
        self._chunk_size = chunk_size
        self._chunk = _OpenChunk()
        self.topics: dict[str, TopicRecord] = {}
        self._schemas: dict[str, Schema] = {}  # by type name
        self._channels: list[Channel] = []  # channel id k + 1 at k
        self._first_message: list[int] = []  # channel ids, in the order of their first message
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._start: int | None = None  # log times of the messages in closed chunks
        self._end = 0
        self._closed = False
        self._file.write(MCAP_MAGIC)
        self._file.write(_record(Header(Profile.ROS2, f"dsgnav {ver} (rosbag2 mcap layout)")))

    def add_topic(self, name: str, type_name: str, qos: list[dict[str, Any]]) -> int:
        """Register a topic (once); returns its channel id."""
        if name in self.topics:
            return self.topics[name].channel_id
        t = normalize_type(type_name)
        schema = self._schemas.get(t)
        if schema is None:
            schema = self._schemas[t] = Schema(
                id=len(self._schemas) + 1,
                name=t,
                encoding=SchemaEncoding.ROS2,
                data=message_definition(t).encode(),
            )
            self._chunk.add(_record(schema))
        channel = Channel(
            id=len(self._channels) + 1,
            topic=name,
            message_encoding=MessageEncoding.CDR,
            schema_id=schema.id,
            metadata=channel_metadata(t, qos),
        )
        self._channels.append(channel)
        self._chunk.add(_record(channel))
        self.topics[name] = TopicRecord(name, t, qos, channel_id=channel.id)
        return channel.id

    def write(self, name: str, data: bytes, log_time: int, publish_time: int = 0) -> None:
        """Append one serialized (CDR) message of a registered topic."""
        self.write_batch(((name, data, log_time, publish_time),))

    def write_batch(self, items: Iterable[tuple[str, bytes, int, int]]) -> None:
        """`write(name, data, log_time, publish_time)` of each item (publish time 0: the log
        time), in one loop: the recorder's writer thread appends each wake-up's messages."""
        topics, first, chunk = self.topics, self._first_message, self._chunk
        chunk_size = self._chunk_size
        parts, index = chunk.parts, chunk.index
        pack, head_size = _MESSAGE_HEAD.pack, _MESSAGE_HEAD.size
        size, start, end, messages = chunk.size, chunk.start, chunk.end, chunk.messages
        try:
            for name, data, log_time, publish_time in items:
                rec = topics[name]
                cid, sequence, n = rec.channel_id, rec.count, len(data)
                head = pack(
                    _MESSAGE, _MESSAGE_FIELDS + n, cid, sequence, log_time, publish_time or log_time
                )
                # nothing below raises: the chunk and the counts stay consistent
                if sequence == 0:
                    first.append(cid)
                rec.count = sequence + 1
                if messages == 0 or log_time < start:
                    start = log_time
                if log_time > end:
                    end = log_time
                offsets = index.get(cid)
                if offsets is None:
                    offsets = index[cid] = []
                offsets.append((log_time, size))
                parts.append(head)
                parts.append(data)
                size += head_size + n
                messages += 1
                if size > chunk_size:
                    chunk.size, chunk.start, chunk.end, chunk.messages = size, start, end, messages
                    self._close_chunk()
                    size = start = end = messages = 0
        finally:
            chunk.size, chunk.start, chunk.end, chunk.messages = size, start, end, messages

    def _close_chunk(self) -> None:
        """Compress the open chunk and write it with its message indexes (a chunk of no
        messages stays open: its schemas and channels go with the next messages)."""
        chunk = self._chunk
        if chunk.messages == 0:
            return
        records = b"".join(chunk.parts)
        compressed = self._compress(records)
        offset = self._file.tell()
        record = _record(
            Chunk(
                compression=self._compression,
                data=compressed,
                message_start_time=chunk.start,
                message_end_time=chunk.end,
                uncompressed_crc=zlib.crc32(records),
                uncompressed_size=len(records),
            )
        )
        builder = RecordBuilder()
        index_offsets: dict[int, int] = {}
        index_start = offset + len(record)
        for cid, entries in chunk.index.items():
            index_offsets[cid] = index_start + builder.count
            MessageIndex(channel_id=cid, records=entries).write(builder)
        indexes = builder.end()
        self._file.write(record)
        self._file.write(indexes)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.start,
                message_end_time=chunk.end,
                chunk_start_offset=offset,
                chunk_length=len(record),
                message_index_offsets=index_offsets,
                message_index_length=len(indexes),
                compression=self._compression,
                compressed_size=len(compressed),
                uncompressed_size=len(records),
            )
        )
        self._start = chunk.start if self._start is None else min(self._start, chunk.start)
        self._end = max(self._end, chunk.end)
        chunk.reset()

    def flush(self) -> None:
        """Close the open chunk (if any) and hand everything to the OS (survives SIGKILL)."""
        self._close_chunk()
        self._file.flush()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def start_ns(self) -> int | None:
        """The earliest log time written (None before the first message)."""
        chunk = self._chunk
        if chunk.messages == 0:
            return self._start
        return chunk.start if self._start is None else min(self._start, chunk.start)

    @property
    def end_ns(self) -> int | None:
        """The latest log time written (None before the first message)."""
        if self._start is None and self._chunk.messages == 0:
            return None
        return max(self._end, self._chunk.end)

    def metadata(self) -> dict[str, Any]:
        """The `rosbag2_bagfile_information` mapping of metadata.yaml."""
        start = self.start_ns or 0
        end = self.end_ns
        duration = (end - start) if end is not None else 0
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

    def _statistics(self) -> Statistics:
        """The summary's Statistics record (per-channel counts in first-message order, as
        mcap's Writer keeps them, so the two files stay byte for byte the same)."""
        return Statistics(
            message_count=self.message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self.start_ns or 0,
            message_end_time=self.end_ns or 0,
            channel_message_counts={
                cid: self.topics[self._channels[cid - 1].topic].count for cid in self._first_message
            },
        )

    def _summary(self, start: int) -> tuple[bytes, int]:
        """The summary section at file offset `start` (schemas, channels, statistics, the
        chunk, attachment and metadata indexes, then a SummaryOffset per group) and the file
        offset of its first SummaryOffset."""
        builder = RecordBuilder()
        groups: list[SummaryOffset] = []
        for opcode, records in (
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [self._statistics()]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ):
            group_start = builder.count
            for r in records:
                r.write(builder)
            groups.append(SummaryOffset(opcode, start + group_start, builder.count - group_start))
        offsets_start = start + builder.count
        for g in groups:
            g.write(builder)
        return builder.end(), offsets_start

    def close(self) -> None:
        """Write the rosbag2 metadata record, the last chunk, the MCAP summary and
        metadata.yaml (the records in the order `mcap.writer.Writer` gives them)."""
        if self._closed:
            return
        self._closed = True
        info = self.metadata()
        f = self._file
        meta = _record(
            Metadata(
                name="rosbag2",
                metadata={
                    "serialized_metadata": yaml.safe_dump(info, sort_keys=False),
                    "ROS_DISTRO": ROS_DISTRO,
                },
            )
        )
        self._metadata_indexes.append(MetadataIndex(f.tell(), len(meta), "rosbag2"))
        f.write(meta)
        self._close_chunk()
        f.write(_record(DataEnd(data_section_crc=0)))  # 0: no data section CRC
        summary_start = f.tell()
        summary, offsets_start = self._summary(summary_start)
        # the footer's CRC covers the summary and the footer up to the CRC itself
        footer = _record(Footer(summary_start, offsets_start, 0))[:-4]
        crc = zlib.crc32(footer, zlib.crc32(summary))
        f.write(summary)
        f.write(footer + struct.pack("<I", crc))
        f.write(MCAP_MAGIC)
        f.flush()
        os.fsync(f.fileno())
        f.close()
        write_metadata_yaml(self.path, info)
