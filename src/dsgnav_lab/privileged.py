"""Ground truth the training environment reports beside the observation: the robot's room
type (per-room-type critic diagnostics) and the asymmetric critic's privileged inputs.

Neither is ever an observation: the actor, the deployed policy (policy_node) and the
evaluations do not read them. `PRIVILEGED_INPUTS` names the entries of the critic's
privileged vector once; `policy_node.model.ModelConfig.critic_privileged` holds only its
width (policy_node may not import this layer), which `train_config.model_config` checks
against `PRIVILEGED_SIZE`.
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the learner (dsgnav_lab.ppo) reads ROOM_TYPES without the simulator
    from sim_node.scene import Scene
    from sim_node.sim import OfficeSim

ROOM_TYPES: tuple[str, ...] = ("target", "hallway", "distractor", "doorway")
"""Room types of the robot's position (`room_type`), by index: a target room (office,
conference room: `dsgnav.labels.TARGET_ROOM_CLASSES`), a hallway, any other room
(`DISTRACTOR_ROOM_CLASSES` but the hallway: bathroom, break room, storage room), and no
room at all (`Scene.room_map` -1: the door cells between rooms)."""
ROOM_TARGET, ROOM_HALLWAY, ROOM_DISTRACTOR, ROOM_DOORWAY = range(len(ROOM_TYPES))

PRIVILEGED_RADII_M: tuple[float, float] = (3.0, 5.0)
"""The discs the first two privileged entries count uncovered target floor in: beyond the
2 m collection radius (inside it everything is covered after a step), what the next few
forward moves of 0.5 m can still cover."""

PRIVILEGED_INPUTS: tuple[str, ...] = (
    "uncovered_floor_3m",
    "uncovered_floor_5m",
    "floor_uncovered",
    "targets_left",
    "time_left",
    "in_target_room",
)
"""The critic's privileged vector, entry by entry, each in [0, 1] (one scale for the
critic's linear inputs):
`uncovered_floor_3m` / `_5m`: uncovered target-room floor (the cells targets are drawn
from, not yet within the collection radius of the robot) within 3 m / 5 m of the robot,
as a share of the disc's area pi r^2; `floor_uncovered`: the share of the scene's target
floor still uncovered; `targets_left`: the share of the episode's targets not yet found;
`time_left`: the share of the episode's steps left (1 - step / max_steps: the value
depends on the time limit); `in_target_room`: 1 when the robot is in a target room.

With `time_left` the critic sees the time limit, so for it a truncation is a terminal
state: `ppo.bootstrap_truncated: false` is the consistent choice (a bootstrap reads V at
`time_left` 0, a state no step of a batch holds, so nothing ever fits it)."""
PRIVILEGED_SIZE = len(PRIVILEGED_INPUTS)

_ROOM_TYPES: weakref.WeakKeyDictionary[Scene, np.ndarray] = weakref.WeakKeyDictionary()


def _room_type_table(scene: Scene) -> np.ndarray:
    """int8[rooms + 1]: the room type of `room_map` value v at index v + 1 (built once
    per scene)."""
    table = _ROOM_TYPES.get(scene)
    if table is None:
        table = np.full(len(scene.rooms) + 1, ROOM_DOORWAY, np.int8)
        for r in scene.rooms:
            kind = ROOM_TARGET if r.is_target else ROOM_HALLWAY if r.kind == "hallway" else None
            table[r.index + 1] = ROOM_DISTRACTOR if kind is None else kind
        _ROOM_TYPES[scene] = table
    return table


def room_type(sim: OfficeSim) -> int:
    """Index into `ROOM_TYPES` of the robot's current cell (as `Scene.room_of` reads it)."""
    s = sim.scene
    x, y, _ = sim.pose
    r = int(math.floor((y - s.origin[1]) / s.resolution))
    c = int(math.floor((x - s.origin[0]) / s.resolution))
    h, w = s.room_map.shape
    room = int(s.room_map[r, c]) if 0 <= r < h and 0 <= c < w else -1
    return int(_room_type_table(s)[room + 1])


def privileged_inputs(sim: OfficeSim, room: int | None = None) -> np.ndarray:
    """float32[PRIVILEGED_SIZE]: `PRIVILEGED_INPUTS` of the simulator's current state
    (`room`: its `room_type`, when the caller has it already)."""
    m = sim.metrics
    near, far = (sim.uncovered_target_floor_m2(r) / (math.pi * r * r) for r in PRIVILEGED_RADII_M)
    floor = m.target_floor_m2
    room = room_type(sim) if room is None else room
    return np.array(
        [
            near,
            far,
            1.0 - m.target_floor_covered_m2 / floor if floor > 0 else 0.0,
            1.0 - m.targets_found / m.num_targets,
            1.0 - m.steps / sim.config.max_steps,
            float(room == ROOM_TARGET),
        ],
        np.float32,
    )
