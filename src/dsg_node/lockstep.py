"""The node graph's lockstep protocol as dsg_node follows it (docs/interfaces.md), no ROS.

Every message of one simulator step carries the stamp `episode_start + step * step_dt`,
but messages on different topics arrive in any order. `Lockstep` matches them: it queues
odometry until the EpisodeInfo whose stamp is <= the odometry's is known, with the
ground-truth DSG stamped exactly like that EpisodeInfo and the latest free space not newer
than it; drops odometry older than the current episode (a late message of the previous
one) and duplicates of a step already observed; after the `done` status of the episode
it waits for the next EpisodeInfo; it numbers steps `round((stamp - start) / step_dt)`.
What the node must do comes out of `drain()` in order: `Start` (reset the observation
builder) and `Step` (observe a pose). The node converts messages; this module sees only
stamps, ids, poses and opaque payloads.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

KEEP = 8  # episode infos / ground-truth payloads / free spaces remembered
MAX_PENDING = 1000  # odometry queued while its episode is unknown

Pose = tuple[int, float, float, float]  # (stamp ns, x, y, yaw) in map


@dataclass
class Episode:
    """What dsg_node knows of one simulator episode (from its EpisodeInfo)."""

    episode_id: int
    stamp_ns: int
    seed: int
    done_stamp_ns: int | None = None  # stamp of the status with done, once seen


@dataclass(frozen=True)
class Start:
    """Reset the observation for `episode` from this ground-truth payload and free space
    (as it was added; None where no free space is needed)."""

    episode: Episode
    payload: bytes
    free_space: Any


@dataclass(frozen=True)
class Step:
    """Observe `pose` as step `step` of episode `episode_id`."""

    episode_id: int
    step: int
    pose: Pose


class Lockstep:
    """Which odometry is which (episode, step), and when its observation can be built."""

    def __init__(self, step_dt_ns: int, needs_free_space: bool = True) -> None:
        """`step_dt_ns` > 0 is the simulator's step length; `needs_free_space` is False where
        the free space comes from the graph itself (place balls)."""
        self.step_dt_ns = int(step_dt_ns)
        self.needs_free_space = needs_free_space
        self.episodes: deque[Episode] = deque(maxlen=KEEP)  # known, by increasing stamp
        self.ground_truths: deque[tuple[int, bytes]] = deque(maxlen=KEEP)  # (stamp, payload)
        self.free_spaces: deque[tuple[int, Any]] = deque(maxlen=KEEP)  # (stamp, free space)
        self.current: Episode | None = None
        self.pending: list[Pose] = []  # odometry not yet observed
        self.recent: deque[Pose] = deque(maxlen=KEEP)  # odometry observed in `current`
        self.next_step = 0

    # ---- inputs -------------------------------------------------------------------------

    def add_episode(self, episode_id: int, stamp_ns: int, seed: int) -> None:
        """An EpisodeInfo; its latched copies are ignored."""
        ep = Episode(int(episode_id), int(stamp_ns), int(seed))
        if any(e.episode_id == ep.episode_id and e.stamp_ns == ep.stamp_ns for e in self.episodes):
            return
        self.episodes.append(ep)
        self.episodes = deque(sorted(self.episodes, key=lambda e: e.stamp_ns), maxlen=KEEP)
        cur = self.current
        if cur is not None and ep.stamp_ns > cur.stamp_ns:
            # odometry taken for the old episode that in fact began this one: redo it
            self.pending.extend(o for o in self.recent if o[0] >= ep.stamp_ns)

    def end_episode(self, episode_id: int, stamp_ns: int) -> None:
        """The status with `done` of an episode: later odometry waits for a new EpisodeInfo."""
        cur = self.current
        if cur is not None and int(episode_id) == cur.episode_id:
            cur.done_stamp_ns = int(stamp_ns)

    def add_ground_truth(self, stamp_ns: int, payload: bytes) -> None:
        self.ground_truths.append((int(stamp_ns), payload))

    def add_free_space(self, stamp_ns: int, free_space: Any) -> None:
        self.free_spaces.append((int(stamp_ns), free_space))

    def add_odometry(self, pose: Pose) -> None:
        """An odometry pose (stamp ns, x, y, yaw); the oldest is dropped past MAX_PENDING."""
        if len(self.pending) >= MAX_PENDING:
            self.pending.pop(0)
        self.pending.append(pose)

    # ---- decisions ----------------------------------------------------------------------

    def episode_of(self, stamp: int) -> Episode | None:
        """The latest known episode that began at or before `stamp`."""
        found = None
        for ep in self.episodes:
            if ep.stamp_ns <= stamp:
                found = ep
        return found

    def start_of(self, ep: Episode) -> Start | None:
        """The Start of `ep` if its ground truth and free space are here."""
        payload = next((p for s, p in reversed(self.ground_truths) if s == ep.stamp_ns), None)
        if payload is None:
            return None
        free_space = None
        if self.needs_free_space:
            older = [f for s, f in self.free_spaces if s <= ep.stamp_ns]
            if not older:
                return None
            free_space = older[-1]
        return Start(ep, payload, free_space)

    def drain(self) -> list[Start | Step]:
        """What to do with every queued odometry whose episode (and its inputs) is known,
        in order; the rest stays queued or is dropped."""
        out: list[Start | Step] = []
        if not self.pending:
            return out
        self.pending.sort(key=lambda o: o[0])
        keep: list[Pose] = []
        for i, pose in enumerate(self.pending):
            stamp = pose[0]
            cur = self.current
            if cur is not None and stamp < cur.stamp_ns:
                continue  # older than the current episode: drop
            ep = self.episode_of(stamp)
            if ep is None:
                keep.append(pose)  # its EpisodeInfo is not here yet
                continue
            if cur is None or ep.stamp_ns > cur.stamp_ns:
                start = self.start_of(ep)
                if start is None:
                    if ep is not self.episodes[-1]:
                        continue  # its inputs never came and the simulator moved on: drop
                    keep.extend(self.pending[i:])  # wait for the episode's inputs
                    break
                out.append(start)
                self.current = cur = ep
                self.next_step = 0
                self.recent.clear()
            if cur.done_stamp_ns is not None and stamp > cur.done_stamp_ns:
                keep.extend(self.pending[i:])  # after the end: a new episode is coming
                break
            step = round((stamp - cur.stamp_ns) / self.step_dt_ns)
            if step < self.next_step:
                continue  # a duplicate or out-of-order odometry of a step already observed
            out.append(Step(cur.episode_id, step, pose))
            self.next_step = step + 1
            self.recent.append(pose)
        self.pending = keep
        return out
