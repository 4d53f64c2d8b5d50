"""Recovery of a killed recording: a truncated .mcap turned back into a complete bag.

A recorder killed outright (SIGKILL) leaves its bag without metadata.yaml and its MCAP
without summary, but every chunk it closed is on disk (`BagWriter.flush`). `recover`
keeps every whole chunk and rewrites the bag as `BagWriter` would have closed it.
"""

from __future__ import annotations

from pathlib import Path

from record_node.bag import METADATA_FILE, BagError
from record_node.definitions import channel_qos
from record_node.writer import BagWriter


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
        w.add_topic(ch.topic, schemas[ch.schema_id].name, channel_qos(ch.metadata))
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
