"""Sensor frames matched to simulator steps for the image policies, no ROS.

An image policy answers step t of an episode from the odometry and the images of that
step. The simulator stamps every message of one step alike (docs/interfaces.md) and its
`episode/status` names the step: (episode_id, step, collision, done). `FrameSync` keys
frames by stamp and releases a step once its status and every frame it needs are here,
in the order the statuses came, so the policy node sees exactly the observations, in
exactly the order, that `dsgnav eval` gives the same policy in-process.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

MAX_KEPT = 64  # stamps held while waiting (a lockstep run holds one or two)


@dataclass(frozen=True)
class StepFrames:
    """Everything the policy needs to answer one step."""

    stamp_ns: int
    episode_id: int
    step: int
    collided: bool
    """the move that led to this step collided (False at step 0)"""
    frames: dict[str, Any]
    """the pose under `pose` (x, y, yaw) and one array per sensor"""


class FrameSync:
    """Collects `pose` and sensor frames by stamp; `drain()` gives the complete steps."""

    def __init__(self, sensors: tuple[str, ...]) -> None:
        self.needed = ("pose", *sensors)
        self.frames: OrderedDict[int, dict[str, Any]] = OrderedDict()
        self.statuses: OrderedDict[int, tuple[int, int, bool, bool]] = OrderedDict()

    def add_frame(self, stamp_ns: int, name: str, value: Any) -> None:
        self.frames.setdefault(int(stamp_ns), {})[name] = value
        self._trim(self.frames)

    def add_status(
        self, stamp_ns: int, episode_id: int, step: int, collision: bool, done: bool
    ) -> None:
        self.statuses[int(stamp_ns)] = (int(episode_id), int(step), bool(collision), bool(done))
        self._trim(self.statuses)

    @staticmethod
    def _trim(d: OrderedDict) -> None:
        while len(d) > MAX_KEPT:
            d.popitem(last=False)

    def drain(self, known: Callable[[int], bool] = lambda ep: True) -> list[StepFrames]:
        """Steps whose status and frames are all here and whose episode is `known` (its
        seed arrived), oldest first; a finished episode's last step needs no answer and
        is dropped with everything older."""
        out = []
        for stamp in list(self.statuses):
            ep, step, collision, done = self.statuses[stamp]
            have = self.frames.get(stamp, {})
            if not done and not (known(ep) and all(k in have for k in self.needed)):
                break  # answer in order: wait for this step's frames and seed
            del self.statuses[stamp]
            frames = self.frames.pop(stamp, {})
            for old in [s for s in self.frames if s < stamp]:
                del self.frames[old]
            if not done:
                out.append(StepFrames(stamp, ep, step, collision and step > 0, frames))
        return out


@dataclass(frozen=True)
class SensedGraph:
    """A graph observation with the sensor images and the odometry pose of its step: the
    input of a policy that reads both (the frontier planner), alike in every driver."""

    graph: Any
    """the step's `dsg_node.observation.GraphObservation`"""
    images: dict[str, Any]
    """one array per sensor the policy reads (`sim_node` renders them)"""
    pose: tuple[float, float, float]
    """x, y, yaw in the odometry frame"""
