"""Episode measures shared by every driver: the paper's four and the task's difficulty.

Each measure is a small named value read from the simulator's episode state once per
step, so the gym environment, the ROS node and the evaluation scripts report the same
numbers. Besides the paper's measures (targets found, collisions, area, path length),
the simulator step (`sim_node.physics.sim_step`) counts diagnostics that say *why* an
episode went as it did: how much of the floor targets can lie on the robot brought
within collection range, how long it stayed in the rooms that hold targets, how often it
only turned, and whether its collisions were glancing (slid on) or stopped it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class EpisodeMetrics:
    """Per-episode measures: the paper's first (area: distinct 1 m x 1 m cells visited),
    then the difficulty diagnostics. Field order is the constructors' positional order; no
    defaults, so a converter that forgets a field fails instead of reporting zero."""

    steps: int
    targets_found: int
    num_targets: int
    collisions: int
    area_explored_m2: float
    path_length_m: float
    turns: int
    """turning steps: a policy that mostly turns explores little whatever it collects"""
    target_room_steps: int
    """steps whose resulting pose lies in a target room (office, conference room): the
    rooms targets are drawn from, so time spent elsewhere can only pass through"""
    collisions_slide: int
    """colliding forward moves that still travelled at least half the forward distance
    (glancing contact the capsule slid along, or contact late in the move): little of
    the step lost"""
    collisions_blocked: int
    """colliding forward moves that travelled less than half the forward distance
    (head-on or cornered: the step was mostly wasted); collisions == slide + blocked"""
    target_floor_m2: float
    """area of the floor targets are drawn from (the reset's target cells, 0.1 m each);
    a property of the scene (and robot radius), the same for each of its episodes"""
    target_floor_covered_m2: float
    """area of that floor whose cell centres came within the collection radius of the
    robot (start pose or after any step). Targets are uniform over the target floor and
    collected within that radius, so its share is about the expected targets found %"""

    @property
    def targets_found_pct(self) -> float:
        return 100.0 * self.targets_found / self.num_targets if self.num_targets else 0.0

    @property
    def turn_steps_pct(self) -> float:
        """Share of steps that were turns, %."""
        return 100.0 * self.turns / self.steps if self.steps else 0.0

    @property
    def target_room_steps_pct(self) -> float:
        """Share of steps that ended in a target room, %."""
        return 100.0 * self.target_room_steps / self.steps if self.steps else 0.0

    @property
    def target_floor_covered_pct(self) -> float:
        """Share of the target floor brought within collection range, %: the expected
        targets-found % of an agent that collects everything in range."""
        if not self.target_floor_m2:
            return 0.0
        return 100.0 * self.target_floor_covered_m2 / self.target_floor_m2

    @property
    def targets_per_cell(self) -> float:
        """Targets found per m^2 explored (1 m cells): how well exploring paid off."""
        return self.targets_found / self.area_explored_m2 if self.area_explored_m2 else 0.0

    def as_dict(self) -> dict[str, float]:
        d = asdict(self)
        for k in (
            "targets_found_pct",
            "turn_steps_pct",
            "target_room_steps_pct",
            "target_floor_covered_pct",
            "targets_per_cell",
        ):
            d[k] = getattr(self, k)
        return d
