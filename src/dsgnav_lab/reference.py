"""Privileged reference agents `oracle` and `sweeper`: what the task allows, not what a robot sees.

Both read the simulator's ground truth, so they live here (in-process evaluation only),
never in `policy_node`, and every table labels them privileged. They bound the task
from above: the `oracle` knows where the targets are; the `sweeper` knows the floor plan
and the room types (not the targets) and covers target-room floor as fast as it can.
docs/task-calibration.md calibrates the office generator against them, so their code and
parameters are frozen: a change here re-measures every number in that document.

Both plan with the real action set on the robot's free space: a breadth-first search
over poses, each forward edge simulated by the simulator's own collider
(`sim_node.physics.capsule_move`) and kept only when it does not collide, each turn one
step of `turn_deg`. All actions cost one step, so the search visits poses in order of
true step cost. Poses are merged on a lattice (`lattice_m` cells x the turn's headings);
each lattice state keeps the exact pose of the first action sequence that reached it, so
a plan replays exactly through `OfficeSim.step`.

- oracle: goes for the uncollected target with the smallest step cost (first pose within
  the collection radius of one) and replans whenever a target is collected;
- sweeper: goes to the reachable pose that maximises (target-room floor within the
  collection radius not covered yet) / (step cost + 1) among poses that promise at least
  `min_gain_m2`, searched up to `horizon` steps (when nothing is left within it, the same
  rule over the whole floor), and replans on arrival or every `replan_every` steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from dsgnav.actions import Action
from policy_node.frontier import disc_sum
from sim_node.physics import capsule_move

MODE_TARGET, MODE_BEST_GAIN = 0, 1
NO_HORIZON = 2**30


@dataclass(frozen=True)
class ReferenceConfig:
    """The reference agents' parameters (frozen with the calibration, see module doc)."""

    lattice_m: float = 0.25
    """size of the position cells that merge poses of one heading in the search"""
    horizon: int = 40
    """sweeper: the largest step cost its gain-per-step search looks at"""
    replan_every: int = 20
    """sweeper: replan after this many steps of a plan at the latest"""
    min_gain_m2: float = 1.0
    """sweeper: a goal must promise this much uncovered floor (m^2), or slivers seen
    through a wall (the 2 m rule is 2D) would hold it, one cell at a time, in the next room;
    only when no such pose is left anywhere does it take slivers"""


@njit(cache=True)
def lattice_search(
    esdf,
    ox,
    oy,
    res,
    x0,
    y0,
    yaw0,
    radius,
    forward,
    turn,
    n_head,
    lat_res,
    stamp,
    mark,
    qx,
    qy,
    qyaw,
    qk,
    qparent,
    qaction,
    qcost,
    mode,
    max_cost,
    targets,
    found,
    collect_r,
    gain,
    gain_max,
    min_gain,
):
    """Breadth-first search over poses from (x0, y0, yaw0); returns (goal, n_states).

    `stamp[state] == mark` marks lattice states seen in this search (no clearing
    between searches). `gain` is an int grid at the ESDF's resolution. Modes: 0 the first
    pose within `collect_r` of an uncollected target; 1 the pose of cost <= max_cost
    (the start excluded) with gain >= min_gain and the largest gain / (cost + 1).
    goal = -1: none.
    """
    h, w = esdf.shape
    lat_w = int(math.ceil(w * res / lat_res))
    lat_h = int(math.ceil(h * res / lat_res))
    r2 = collect_r * collect_r
    head = 0
    tail = 1
    qx[0], qy[0], qyaw[0], qk[0], qparent[0], qaction[0], qcost[0] = x0, y0, yaw0, 0, -1, -1, 0
    lc = int((x0 - ox) / lat_res)
    lr = int((y0 - oy) / lat_res)
    stamp[(lr * lat_w + lc) * n_head] = mark
    best = -1
    best_score = 0.0
    cap = qx.shape[0]
    while head < tail:
        i = head
        head += 1
        x, y, yaw, k, cost = qx[i], qy[i], qyaw[i], qk[i], qcost[i]
        if mode != MODE_TARGET and best >= 0 and best_score * (cost + 1.0) >= gain_max:
            break  # no pose this far or farther can score higher (gain <= gain_max)
        if mode == MODE_TARGET:
            for t in range(targets.shape[0]):
                if not found[t]:
                    dx = targets[t, 0] - x
                    dy = targets[t, 1] - y
                    if dx * dx + dy * dy <= r2:
                        return i, tail
        else:
            gc = int(math.floor((x - ox) / res))
            gr = int(math.floor((y - oy) / res))
            g = gain[gr, gc] if i > 0 else 0
            if g >= min_gain:
                score = g / (cost + 1.0)
                if score > best_score:
                    best_score = score
                    best = i
            if cost >= max_cost:
                continue
        for a in range(3):
            if a == 0:
                nx, ny, _, collided = capsule_move(
                    esdf, ox, oy, res, x, y, math.cos(yaw), math.sin(yaw), forward, radius
                )
                if collided:
                    continue
                nyaw = yaw
                nk = k
            else:
                dyaw = turn if a == 1 else -turn
                nyaw = math.atan2(math.sin(yaw + dyaw), math.cos(yaw + dyaw))
                nx, ny = x, y
                nk = (k + 1) % n_head if a == 1 else (k - 1 + n_head) % n_head
            lc = int((nx - ox) / lat_res)
            lr = int((ny - oy) / lat_res)
            if lc < 0 or lr < 0 or lc >= lat_w or lr >= lat_h:
                continue
            s = (lr * lat_w + lc) * n_head + nk
            if stamp[s] == mark or tail >= cap:
                continue
            stamp[s] = mark
            qx[tail], qy[tail], qyaw[tail], qk[tail] = nx, ny, nyaw, nk
            qparent[tail], qaction[tail], qcost[tail] = i, a, cost + 1
            tail += 1
    return best, tail


@njit(cache=True)
def cover_and_lower_gain(covered, target, gain, ox, oy, res, x, y, radius):
    """Mark target cells within `radius` of the cell of (x, y) covered; lower `gain`.

    gain[c] counts the uncovered target cells within `radius` of cell c (centre to
    centre), so standing in cell c covers exactly what gain[c] promised, and each newly
    covered cell lowers gain by one on its own disc. Returns the number newly covered.
    """
    h, w = covered.shape
    n = int(math.ceil(radius / res))
    cc = int(math.floor((x - ox) / res))
    cr = int(math.floor((y - oy) / res))
    r2 = (radius / res) ** 2 + 1e-9
    newly = 0
    for r in range(max(0, cr - n), min(h, cr + n + 1)):
        for c in range(max(0, cc - n), min(w, cc + n + 1)):
            if not target[r, c] or covered[r, c]:
                continue
            if (c - cc) * (c - cc) + (r - cr) * (r - cr) > r2:
                continue
            covered[r, c] = True
            newly += 1
            for r1 in range(max(0, r - n), min(h, r + n + 1)):
                for c1 in range(max(0, c - n), min(w, c + n + 1)):
                    if (c1 - c) * (c1 - c) + (r1 - r) * (r1 - r) <= r2:
                        gain[r1, c1] -= 1
    return newly


def disc_gain(target: np.ndarray, res: float, radius: float) -> np.ndarray:
    """int32 grid: target cells within `radius` of each cell (centre to centre): the
    frontier planner's disc sum (`policy_node.frontier.disc_sum`) of the target grid."""
    return np.rint(disc_sum(target.astype(np.float64), res, radius)).astype(np.int32)


class _Workspace:
    """Search buffers, shared by every reference agent of the process (they plan in turn)."""

    def __init__(self) -> None:
        self.size = 0
        self.mark = 0

    def ensure(self, n_states: int) -> None:
        if n_states > self.size:
            self.size = n_states
            self.stamp = np.zeros(n_states, np.int32)
            self.mark = 0
            self.qx = np.empty(n_states, np.float64)
            self.qy = np.empty(n_states, np.float64)
            self.qyaw = np.empty(n_states, np.float64)
            self.qk = np.empty(n_states, np.int32)
            self.qparent = np.empty(n_states, np.int32)
            self.qaction = np.empty(n_states, np.int8)
            self.qcost = np.empty(n_states, np.int32)


_WORK = _Workspace()


class ReferenceAgent:
    """Shared machinery of the privileged agents: the attached simulator and the search."""

    name = "reference"
    privileged = True
    observation_config = None

    def __init__(self, config: ReferenceConfig | None = None) -> None:
        self.config = config or ReferenceConfig()
        self._sim: Any = None
        self._plan: list[int] = []
        self._plan_poses: list[tuple[float, float, float]] = []

    def attach(self, sim: Any) -> None:
        """Read the ground truth of `sim` (an `OfficeSim` just reset) for this episode."""
        self._sim = sim
        self._plan, self._plan_poses = [], []
        c = sim.config
        n_head = 2.0 * math.pi / math.radians(c.turn_deg)
        if abs(n_head - round(n_head)) > 1e-6:
            raise ValueError(f"reference agents need a turn that divides 360 deg, not {c.turn_deg}")
        self._n_head = int(round(n_head))

    def reset(self, seed: int) -> None:
        self._plan, self._plan_poses = [], []

    def _search(
        self, mode: int, max_cost: int, gain: np.ndarray, min_gain: int = 1
    ) -> list[tuple[int, tuple]]:
        """The plan [(action, pose after it)] to the goal of `mode`, or [] when none."""
        sim = self._sim
        s, c = sim.scene, sim.config
        lat = self.config.lattice_m
        h, w = s.esdf.shape
        n_states = int(math.ceil(h * s.resolution / lat) * math.ceil(w * s.resolution / lat))
        n_states *= self._n_head
        _WORK.ensure(n_states)
        _WORK.mark += 1
        x, y, yaw = sim.pose
        wk = _WORK
        goal, _ = lattice_search(
            s.esdf,
            s.origin[0],
            s.origin[1],
            s.resolution,
            x,
            y,
            yaw,
            c.robot_radius_m,
            c.forward_m,
            math.radians(c.turn_deg),
            self._n_head,
            lat,
            wk.stamp,
            wk.mark,
            wk.qx,
            wk.qy,
            wk.qyaw,
            wk.qk,
            wk.qparent,
            wk.qaction,
            wk.qcost,
            mode,
            max_cost,
            sim.target_xy,
            sim.found,
            c.collect_radius_m,
            gain,
            int(gain.max()),
            min_gain,
        )
        plan = []
        i = int(goal)
        while i > 0:
            plan.append((int(wk.qaction[i]), (wk.qx[i], wk.qy[i], wk.qyaw[i])))
            i = int(wk.qparent[i])
        return plan[::-1]

    def _follow(self) -> int | None:
        """The next planned action if the robot is where the plan said it would be."""
        if self._plan and self._plan_poses:
            if self._plan_poses[0] != self._sim.pose:
                self._plan, self._plan_poses = [], []
                return None
            self._plan_poses.pop(0)
            return self._plan.pop(0)
        return None

    def _set_plan(self, plan: list[tuple[int, tuple]]) -> None:
        self._plan = [a for a, _ in plan]
        self._plan_poses = [self._sim.pose] + [p for _, p in plan[:-1]]


class OraclePolicy(ReferenceAgent):
    """Knows the targets: the nearest uncollected one by true step cost (module doc)."""

    name = "oracle"

    def attach(self, sim: Any) -> None:
        super().attach(sim)
        self._found = int(sim.found.sum())
        self._no_gain = np.zeros((1, 1), np.int32)

    def act(self, obs: Any, rng: np.random.Generator, collided: bool = False) -> int:
        found = int(self._sim.found.sum())
        if found != self._found:  # a target was collected: replan
            self._found, self._plan, self._plan_poses = found, [], []
        a = self._follow()
        if a is not None:
            return a
        self._set_plan(self._search(MODE_TARGET, 0, self._no_gain))
        a = self._follow()
        return Action.TURN_LEFT if a is None else a


class SweeperPolicy(ReferenceAgent):
    """Knows the floor plan and room types: covers target-room floor fast (module doc)."""

    name = "sweeper"

    def attach(self, sim: Any) -> None:
        from sim_node.sim import target_floor_cells

        super().attach(sim)
        s = sim.scene
        key = (s.name, s.generator, sim.config.robot_radius_m, sim.config.collect_radius_m)
        if _GAIN.get("key") != key:
            target = np.zeros(s.esdf.size, np.bool_)
            target[target_floor_cells(s, sim.config.robot_radius_m)] = True
            target = target.reshape(s.esdf.shape)
            _GAIN.update(key=key, target=target, gain=disc_gain(target, s.resolution, key[3]))
        self._target = _GAIN["target"]
        self._gain = _GAIN["gain"].copy()
        self._covered = np.zeros(self._target.shape, np.bool_)
        self._since_plan = 0
        self._cover()

    def _cover(self) -> None:
        s, (x, y, _) = self._sim.scene, self._sim.pose
        cover_and_lower_gain(
            self._covered,
            self._target,
            self._gain,
            s.origin[0],
            s.origin[1],
            s.resolution,
            x,
            y,
            self._sim.config.collect_radius_m,
        )

    def act(self, obs: Any, rng: np.random.Generator, collided: bool = False) -> int:
        self._cover()
        if self._since_plan >= self.config.replan_every:
            self._plan, self._plan_poses = [], []
        a = self._follow()
        if a is None:
            least = max(1, int(round(self.config.min_gain_m2 / self._sim.scene.resolution**2)))
            plan = self._search(MODE_BEST_GAIN, self.config.horizon, self._gain, least)
            if not plan:  # nothing left within the horizon: the same rule, no horizon
                plan = self._search(MODE_BEST_GAIN, NO_HORIZON, self._gain, least)
            if not plan:  # only slivers left anywhere: take those too
                plan = self._search(MODE_BEST_GAIN, NO_HORIZON, self._gain, 1)
            self._set_plan(plan)
            self._since_plan = 0
            a = self._follow()
        self._since_plan += 1
        return Action.TURN_LEFT if a is None else a


_GAIN: dict[str, Any] = {}

AGENTS = {"oracle": OraclePolicy, "sweeper": SweeperPolicy}
"""The implementations of `policy_node.spec`'s privileged names (tests/test_reference_agents.py
keeps the two equal)."""


def make_reference(name: str, config: ReferenceConfig | None = None) -> ReferenceAgent:
    """A privileged reference agent by name (`oracle`, `sweeper`)."""
    if name not in AGENTS:
        raise ValueError(f"unknown reference agent {name!r} (known: {', '.join(AGENTS)})")
    return AGENTS[name](config)
