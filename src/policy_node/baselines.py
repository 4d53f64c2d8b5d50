"""The one policy interface every driver uses, and the scripted baselines `random` and `bump`.

A `Policy` is called once per step with the latest observation and the episode's RNG:
`act(obs, rng, collided=...) -> action` (an int of `dsgnav.actions.Action`). The driver
(in-process evaluation, the gymnasium env loop, or the ROS policy node) passes
`collided`: whether the previous step's move was blocked (`StepResult.collision` of the
simulator, the collision flag of the last step on the node graph; False on the first
step). `reset(seed)` starts an episode; all randomness a policy uses comes from the
`rng` it is handed (seeded per episode by the driver), so any driver replays the same
episode. Learned policies implement the same protocol (`policy_node.policies.GnnPolicy`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from dsgnav.actions import NUM_ACTIONS, Action


@runtime_checkable
class Policy(Protocol):
    """Chooses one discrete action per step."""

    name: str

    def reset(self, seed: int) -> None:
        """Start an episode (clear per-episode state)."""

    def act(self, obs: Any, rng: np.random.Generator, collided: bool = False) -> int:
        """Action for this step; `collided`: the previous step's move was blocked."""


class RandomPolicy:
    """Uniformly random actions: the floor any learned policy must beat."""

    name = "random"

    def reset(self, seed: int) -> None:
        pass

    def act(self, obs: Any, rng: np.random.Generator, collided: bool = False) -> int:
        return int(rng.integers(NUM_ACTIONS))


@dataclass
class BumpConfig:
    """How far the bump policy turns after a collision (in 8-degree turn steps)."""

    min_turns: int = 4
    """Fewest turn steps after a bump (4 x 8 deg = 32 deg)."""
    max_turns: int = 22
    """Most turn steps after a bump (22 x 8 deg = 176 deg)."""

    def __post_init__(self) -> None:
        if not 1 <= self.min_turns <= self.max_turns:
            raise ValueError("need 1 <= min_turns <= max_turns")


class BumpPolicy:
    """Go forward; after a collision turn a random way by a random angle, then go on.

    The turn direction and the number of turn steps are drawn once per bump, so the robot
    turns away consistently instead of dithering; a bump while turning is ignored.
    """

    name = "bump"

    def __init__(self, config: BumpConfig | None = None) -> None:
        self.config = config or BumpConfig()
        self._turn_action = Action.TURN_LEFT
        self._turns_left = 0

    def reset(self, seed: int) -> None:
        self._turns_left = 0

    def act(self, obs: Any, rng: np.random.Generator, collided: bool = False) -> int:
        if collided and self._turns_left == 0:
            self._turn_action = Action.TURN_LEFT if rng.random() < 0.5 else Action.TURN_RIGHT
            self._turns_left = int(rng.integers(self.config.min_turns, self.config.max_turns + 1))
        if self._turns_left > 0:
            self._turns_left -= 1
            return self._turn_action
        return Action.FORWARD
