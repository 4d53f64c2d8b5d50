"""Where an episode goes: measures of the robot's path, by replaying a report's episodes.

The paper's measures and the simulator's diagnostics say how much an agent found; these
say where its steps went (the diagnostics of issue 27: it reached the target wing late,
sat confined, walked where it had been). An episode is a pure function of (scene,
generator, episode seed, actions), so they are computed after the fact from any
`dsgnav eval --json` report, for every driver alike, by stepping the simulator through
the recorded actions (a replay whose targets found differ from the report's is an error:
the report is not of this code's simulator).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dsgnav.actions import Action
from dsgnav.files import read_json, write_json_atomic
from dsgnav_lab.privileged import ROOM_DISTRACTOR, ROOM_HALLWAY, ROOM_TARGET, room_type

CONFINED_WINDOW = 40
"""steps of a window whose poses all lie within `CONFINED_RADIUS_M` of their centroid"""
CONFINED_RADIUS_M = 1.0
CELL_M = 1.0  # the paper's area cells: a forward move into a visited one revisits

PATHS: dict[str, str] = {
    "first_target_room_step": "First step in a target room",
    "never_target_room_pct": "Never in a target room %",
    "hallway_steps_pct": "Steps in hallways %",
    "distractor_steps_pct": "Steps in distractor rooms %",
    "confined_steps_pct": "Confined steps %",
    "revisit_forward_pct": "Forward moves into visited cells %",
}
"""The path measures, in table order, with their headers. `first_target_room_step`: the
steps taken before the robot first stood in a target room (0: it started in one; the
episode's length when it never did); confined: a step whose last 40 poses all lie within
1 m of their centroid; revisits: forward moves ending in a 1 m cell visited before (a 0.5
m move often ends in the cell it started in, so a straight sweep over new floor scores
about 50%: compare agents, the privileged sweeper's is about 51%)."""


class ReplayMismatch(ValueError):
    """A report whose episodes this code's simulator does not replay to its results."""


def path_measures(poses: np.ndarray, rooms: np.ndarray, actions: Sequence[int]) -> dict[str, float]:
    """The `PATHS` of one episode from its poses float[T+1, 2] (start first), the room
    type of each pose int[T+1] and its T actions."""
    steps = len(actions)
    in_target = np.flatnonzero(rooms == ROOM_TARGET)
    first = int(in_target[0]) if in_target.size else steps
    after = rooms[1:]
    confined = 0
    if steps + 1 >= CONFINED_WINDOW:
        win = np.lib.stride_tricks.sliding_window_view(poses, CONFINED_WINDOW, axis=0)
        centre = win.mean(axis=2, keepdims=True)
        spread = np.sqrt(((win - centre) ** 2).sum(axis=1)).max(axis=1)
        confined = int((spread <= CONFINED_RADIUS_M).sum())
    cells = np.floor(poses / CELL_M).astype(np.int64)
    keys = cells[:, 0] * 1_000_003 + cells[:, 1]
    first_seen = {}
    for t, k in enumerate(keys.tolist()):
        first_seen.setdefault(k, t)
    forward = [t for t, a in enumerate(actions) if a == Action.FORWARD]
    revisits = sum(first_seen[keys[t + 1]] < t + 1 for t in forward)
    pct = 100.0 / steps if steps else 0.0
    return {
        "first_target_room_step": float(first),
        "never_target_room_pct": 0.0 if in_target.size else 100.0,
        "hallway_steps_pct": float((after == ROOM_HALLWAY).sum()) * pct,
        "distractor_steps_pct": float((after == ROOM_DISTRACTOR).sum()) * pct,
        "confined_steps_pct": confined * pct,
        "revisit_forward_pct": 100.0 * revisits / len(forward) if forward else 0.0,
    }


def replay_episode(sim: Any, scene: str, seed: int, actions: Sequence[int]) -> dict[str, Any]:
    """Step `sim` (an `OfficeSim`) through one episode: its `PATHS` and targets found."""
    sim.reset(scene, int(seed))
    poses = np.empty((len(actions) + 1, 2))
    rooms = np.empty(len(actions) + 1, np.int64)
    poses[0], rooms[0] = sim.pose[:2], room_type(sim)
    for t, a in enumerate(actions):
        sim.step(int(a))
        poses[t + 1], rooms[t + 1] = sim.pose[:2], room_type(sim)
    return {**path_measures(poses, rooms, actions), "targets_found": sim.metrics.targets_found}


def report_paths(report: dict[str, Any], cache: Path | None = None) -> list[dict[str, float]]:
    """The `PATHS` of every episode of a `dsgnav eval --json` report (kept in `cache`, a
    JSON file, once computed); `ReplayMismatch` when a replay finds other targets."""
    key = {
        "episodes": len(report["episodes"]),
        "actions_digest": report["settings"].get("actions_digest"),
        "generator": report["settings"]["generator"],
        "measures": list(PATHS),
    }
    if cache is not None:
        kept = read_json(cache)
        if kept and kept.get("key") == key:  # the same report, measured by the same code
            return kept["paths"]
    from sim_node.sim import OfficeSim, SimConfig

    sim = OfficeSim(SimConfig(sensors=(), generator=int(report["settings"]["generator"])))
    out = []
    for e in report["episodes"]:
        got = replay_episode(sim, e["scene"], e["seed"], e["actions"])
        want = e["metrics"]["targets_found"]
        if not math.isclose(got.pop("targets_found"), want):
            raise ReplayMismatch(
                f"{e['scene']} seed {e['seed']}: the replay finds other targets than the "
                f"report's {want:g} (a report of another simulator version?)"
            )
        out.append(got)
    if cache is not None:
        write_json_atomic(cache, {"key": key, "paths": out})
    return out
