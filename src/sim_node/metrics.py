"""Episode measures shared by every driver: targets found, collisions, area, path length.

Each measure is a small named value read from the simulator's episode state once per
step, so the gym environment, the ROS node and the evaluation scripts report the same
numbers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class EpisodeMetrics:
    """The paper's per-episode measures (area: distinct 1 m x 1 m cells visited)."""

    steps: int
    targets_found: int
    num_targets: int
    collisions: int
    area_explored_m2: float
    path_length_m: float

    @property
    def targets_found_pct(self) -> float:
        return 100.0 * self.targets_found / self.num_targets if self.num_targets else 0.0

    def as_dict(self) -> dict[str, float]:
        d = asdict(self)
        d["targets_found_pct"] = self.targets_found_pct
        return d
