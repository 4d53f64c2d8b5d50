"""Recovery of a killed recording: a truncated .mcap turned back into a complete bag.

A recorder killed outright (SIGKILL) leaves its bag without metadata.yaml and its MCAP
without summary, but every chunk it closed is on disk (`BagWriter.flush`). `recover`
keeps every whole chunk and rewrites the bag as `BagWriter` would have closed it.

The input is never destroyed: a file that is not MCAP is refused untouched, a bag that is
already complete is left as it is, and the truncated original stays beside the recovered
file as `<name>.mcap.truncated` (a name no bag reader takes for the bag's data).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from record_node.bag import METADATA_FILE, BagError
from record_node.definitions import channel_qos
from record_node.writer import MCAP_MAGIC, BagWriter

BACKUP_SUFFIX = ".truncated"


@dataclass
class Recovery:
    """What `recover_bag` did: messages kept of those read, bytes cut, where the original is."""

    kept: int
    read: int
    size_bytes: int
    cut_bytes: int
    backup: Path | None  # the truncated original; None when nothing was rewritten

    def summary(self, bag: str | Path) -> str:
        """The one line `dsgnav bag recover` prints."""
        if self.backup is None:
            return f"{bag}: already complete ({self.kept} messages); nothing to recover"
        dropped = self.read - self.kept
        return (
            f"{bag}: recovered {self.kept} of {self.read} messages read"
            + (f" ({dropped} on channels the file never declared)" if dropped else "")
            + f"; {self.cut_bytes / 1024:.1f} KiB of {self.size_bytes / 1024:.1f} KiB cut after "
            f"the last whole record; original kept as {self.backup}"
        )


def _complete(p: Path) -> int | None:
    """The message count of a bag that needs no recovery (metadata + summary), else None."""
    if not (p / METADATA_FILE).is_file():
        return None
    from record_node.reader import bag_topics

    try:
        return sum(t.count for t in bag_topics(p))
    except (BagError, OSError):
        return None


def recover_bag(path: str | Path) -> Recovery:
    """Complete a bag whose recorder was killed: keep every whole chunk, rewrite the MCAP
    with its summary and write metadata.yaml; the original stays as `*.mcap.truncated`."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    p = Path(path)
    files = sorted(p.glob("*.mcap")) if p.is_dir() else []
    if not files:
        raise BagError(f"{p}: not a bag directory with an .mcap file")
    src = files[0]
    with open(src, "rb") as f:
        magic = f.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        raise BagError(f"{src}: not an MCAP file (no MCAP magic); left untouched")
    count = _complete(p)
    if count is not None:
        return Recovery(count, count, src.stat().st_size, 0, None)
    backup = src.with_name(src.name + BACKUP_SUFFIX)
    if backup.exists():
        raise BagError(f"{p}: {backup.name} exists (a recovery already ran); move it away first")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    good_end = len(MCAP_MAGIC)
    size = src.stat().st_size
    with open(src, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                good_end = f.tell()
        except (McapError, EOFError, ValueError, KeyError, OSError, struct.error):
            pass  # truncated: keep what came before the cut
    usable = {cid for cid, ch in channels.items() if ch.schema_id in schemas}
    kept = [m for m in messages if m.channel_id in usable]
    tmp = p.parent / f".{p.name}.recover"
    w = BagWriter(tmp, mcap_name=src.name)
    for cid in sorted(usable):
        ch = channels[cid]
        w.add_topic(ch.topic, schemas[ch.schema_id].name, channel_qos(ch.metadata))
    kept.sort(key=lambda m: m.log_time)
    for m in kept:
        w.write(channels[m.channel_id].topic, m.data, m.log_time, m.publish_time)
    w.close()
    src.rename(backup)  # the original first: from here on nothing is overwritten
    (tmp / w.mcap_name).replace(src)
    (tmp / METADATA_FILE).replace(p / METADATA_FILE)
    for leftover in tmp.iterdir():
        leftover.unlink()
    tmp.rmdir()
    return Recovery(len(kept), len(messages), size, max(0, size - good_end), backup)


def recover(path: str | Path) -> int:
    """`recover_bag`, returning the number of messages kept."""
    return recover_bag(path).kept
