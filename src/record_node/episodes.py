"""A recording grouped by episode, for offline learning and for `bag info`.

Episode boundaries are the recorded EpisodeInfo messages: a message that carries
`episode_id` (our types) belongs to that episode, any other (odometry, images, IMU,
markers, DSG snapshots) to the episode whose EpisodeInfo came last before it. A step of an
episode is a `Transition`: the observation, the command answering it, and the
EpisodeStatus that followed.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dsgnav import topics as T
from record_node.definitions import TopicRecord, topic_matches
from record_node.reader import bag_topics, read_messages


@dataclass
class EpisodeSummary:
    """What `bag info` says about one episode."""

    episode_id: int
    scene: str = ""
    generator: int = 0  # office generator version of the scene name (0: no EpisodeInfo)
    seed: int = 0
    steps: int = 0
    targets_found: int = 0
    targets_total: int = 0
    episode_return: float = 0.0
    done: bool = False


def episode_summaries(path: str | Path, recorded: list[TopicRecord]) -> list[EpisodeSummary]:
    """One summary per episode, in episode-id order, from the EpisodeInfo / EpisodeStatus
    messages among the `recorded` topics of the bag (none: no episodes)."""
    want = {T.EPISODE_INFO.type, T.EPISODE_STATUS.type}
    ep_topics = [t.name for t in recorded if t.type in want]
    eps: dict[int, EpisodeSummary] = {}
    if ep_topics:
        for _, _, m in read_messages(path, ep_topics):
            e = eps.setdefault(int(m.episode_id), EpisodeSummary(int(m.episode_id)))
            if hasattr(m, "scene_name"):  # EpisodeInfo
                e.scene, e.seed = m.scene_name, int(m.seed)
                # a bag from before the field has none (or 0): those were all version 1
                e.generator = int(getattr(m, "generator_version", 0)) or 1
            else:  # EpisodeStatus
                e.steps = max(e.steps, int(m.step))
                e.targets_found, e.targets_total = int(m.targets_found), int(m.targets_total)
                e.episode_return, e.done = float(m.episode_return), e.done or bool(m.done)
    return [eps[k] for k in sorted(eps)]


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
            if topic_matches(k, name):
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
