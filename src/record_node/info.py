"""What `dsgnav bag info` says about a bag: topics, counts, time span, size, episodes."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from record_node.bag import mcap_path
from record_node.definitions import TopicRecord
from record_node.episodes import EpisodeSummary, episode_summaries
from record_node.reader import bag_topics, read_summary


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


def bag_info(path: str | Path) -> BagInfo:
    """Summarise a bag; episodes come from its EpisodeInfo / EpisodeStatus messages."""
    f = mcap_path(path)
    recorded = bag_topics(path)
    stats = read_summary(path).statistics
    return BagInfo(
        str(path),
        recorded,
        int(stats.message_start_time if stats else 0),
        int(stats.message_end_time if stats else 0),
        f.stat().st_size,
        episode_summaries(path, recorded),
    )
