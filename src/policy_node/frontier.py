"""`frontier`: the classical reference planner, on what the robot has observed and nothing else.

What a robotics user would run instead of a learned policy: frontier exploration with a
coverage goal. It reads what a robot has: each step's graph observation (the unpruned
revealed DSG: places with their clearance and edges to rooms, rooms with their class),
the local ESDF crop of its sensor (`esdf_crop`: 6.4 m around the robot) and its
odometry pose, delivered together as one `policy_node.frames.SensedGraph` by both
drivers (`dsgnav eval` and the node graph). It never sees the floor plan, the unrevealed
graph or the targets (tests/test_frontier.py changes those and gets the same decisions).
It is not privileged; every table labels it "classical (non-privileged)".

Each step:

1. **map**: the ESDF crops so far, resampled into a map grid (odometry frame), make the
   known ESDF; each revealed place says the disc of its clearance is free floor
   (observed, though maybe beyond the crops) and lends its room to the floor within
   `room_radius_m` of it (nearest place wins); the floor within the collection radius of
   the trajectory is covered;
2. **goals**: the sweeper's rule on the observed map: the lattice pose maximising
   (uncovered observed target-room floor within the collection radius + `frontier_m2` x
   frontier cells within it) / (step cost + 1), where target-room floor is observed
   floor whose place is in a room of a target type, and a frontier cell is known free
   space next to space no crop has covered;
3. **plan**: breadth-first search over the sweeper's pose lattice (forward 0.5 m or a
   turn; 0.25 m cells x the turn's headings), a forward move kept when the known ESDF
   stays above the robot radius + a margin along it, so a plan stays in observed free
   space and replays as planned; replanned every `replan_every` steps, on arrival, or
   when the robot is not where the plan said.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from dsg_node.observation import F_CLASS, F_ESDF, F_TRAVERSED, ObservationConfig
from dsgnav.actions import FORWARD_M, TURN_RAD, Action
from dsgnav.labels import TARGET_ROOM_CLASS_IDS
from dsgnav.layers import PLACES, ROOMS
from policy_node.frames import SensedGraph

NO_HORIZON = 2**30
UNKNOWN = -1.0  # the map's ESDF where no crop has been: an obstacle to the planner


@dataclass(frozen=True)
class FrontierConfig:
    """The frontier planner's parameters (frozen once its first numbers are committed)."""

    cell_m: float = 0.1
    """map grid cell (the ESDF's resolution)"""
    half_extent_m: float = 40.0
    """the map covers this far from the start in x and y"""
    lattice_m: float = 0.25
    """size of the position cells that merge poses of one heading in the search"""
    robot_radius_m: float = 0.125
    """the robot's footprint radius (the capsule's)"""
    clearance_margin_m: float = 0.03
    """a planned move keeps the ESDF >= radius + this (sampled every 5 cm)"""
    cover_radius_m: float = 2.0
    """floor within this of the trajectory is covered (the task's collection radius)"""
    crop_resolution_m: float = 0.1
    """the ESDF crop's cell (the sensor's `esdf_crop_resolution_m`)"""
    room_radius_m: float = 1.0
    """floor within this of a place belongs to the nearest place's room"""
    frontier_m2: float = 0.02
    """gain (m^2 of floor) promised per frontier cell within the collection radius"""
    horizon: int = 40
    """the largest step cost the gain-per-step search looks at first"""
    replan_every: int = 10
    """replan after this many steps of a plan at the latest"""
    min_gain_m2: float = 1.0
    """a goal must promise this much gain (m^2), unless nothing else is left"""
    pose_tolerance_m: float = 0.02
    """the robot is where the plan said when within this"""


# ---- the map -------------------------------------------------------------------------------


@njit(cache=True)
def stamp_crop(esdf, known, ox, oy, res, crop, crop_res, x, y, yaw):
    """Resample the robot-centred, heading-aligned crop (row 0 ahead, column 0 left) into
    the map cells whose centres it covers (bilinear between the crop's cell centres)."""
    h, w = esdf.shape
    n_r, n_c = crop.shape
    half = 0.5 * max(n_r, n_c) * crop_res * math.sqrt(2.0)
    c, s = math.cos(yaw), math.sin(yaw)
    c0 = max(0, int(math.floor((x - half - ox) / res)))
    c1 = min(w - 1, int(math.floor((x + half - ox) / res)))
    r0 = max(0, int(math.floor((y - half - oy) / res)))
    r1 = min(h - 1, int(math.floor((y + half - oy) / res)))
    for r in range(r0, r1 + 1):
        dy = oy + (r + 0.5) * res - y
        for col in range(c0, c1 + 1):
            dx = ox + (col + 0.5) * res - x
            fwd = c * dx + s * dy
            left = -s * dx + c * dy
            fi = 0.5 * n_r - 0.5 - fwd / crop_res  # crop row
            fj = 0.5 * n_c - 0.5 - left / crop_res  # crop column
            i0 = int(math.floor(fi))
            j0 = int(math.floor(fj))
            if i0 < 0 or j0 < 0 or i0 + 1 >= n_r or j0 + 1 >= n_c:
                continue
            ti, tj = fi - i0, fj - j0
            a = crop[i0, j0] * (1.0 - tj) + crop[i0, j0 + 1] * tj
            b = crop[i0 + 1, j0] * (1.0 - tj) + crop[i0 + 1, j0 + 1] * tj
            esdf[r, col] = a * (1.0 - ti) + b * ti
            known[r, col] = True


@njit(cache=True)
def stamp_places(floor, owner, owner_d, ox, oy, res, xy, clearance, index, room_r):
    """Each place's clearance disc is observed floor (`floor` = True); within `room_r`
    the nearest place owns the cell (`owner` = its index, for its room)."""
    h, w = floor.shape
    for i in range(xy.shape[0]):
        reach = max(clearance[i], room_r)
        px, py = xy[i, 0], xy[i, 1]
        c0 = max(0, int(math.floor((px - reach - ox) / res)))
        c1 = min(w - 1, int(math.floor((px + reach - ox) / res)))
        r0 = max(0, int(math.floor((py - reach - oy) / res)))
        r1 = min(h - 1, int(math.floor((py + reach - oy) / res)))
        for r in range(r0, r1 + 1):
            cy = oy + (r + 0.5) * res - py
            for col in range(c0, c1 + 1):
                cx = ox + (col + 0.5) * res - px
                d = math.sqrt(cx * cx + cy * cy)
                if d < clearance[i]:
                    floor[r, col] = True
                if d <= room_r and d < owner_d[r, col]:
                    owner_d[r, col] = d
                    owner[r, col] = index[i]


@njit(cache=True)
def cover_disc(covered, ox, oy, res, x, y, radius):
    """Mark the cells whose centres lie within `radius` of (x, y) covered."""
    h, w = covered.shape
    n = int(math.ceil(radius / res)) + 1
    cc = int(math.floor((x - ox) / res))
    cr = int(math.floor((y - oy) / res))
    r2 = radius * radius
    for r in range(max(0, cr - n), min(h, cr + n + 1)):
        cy = oy + (r + 0.5) * res - y
        for c in range(max(0, cc - n), min(w, cc + n + 1)):
            cx = ox + (c + 0.5) * res - x
            if cx * cx + cy * cy <= r2:
                covered[r, c] = True


@njit(cache=True, inline="always")
def _esdf_at(esdf, ox, oy, res, x, y):
    """Bilinear map ESDF at (x, y) between cell centres; outside the grid: UNKNOWN."""
    h, w = esdf.shape
    fx = (x - ox) / res - 0.5
    fy = (y - oy) / res - 0.5
    c0 = int(math.floor(fx))
    r0 = int(math.floor(fy))
    if c0 < 0 or r0 < 0 or c0 + 1 >= w or r0 + 1 >= h:
        return -1.0
    tx, ty = fx - c0, fy - r0
    a = esdf[r0, c0] * (1.0 - tx) + esdf[r0, c0 + 1] * tx
    b = esdf[r0 + 1, c0] * (1.0 - tx) + esdf[r0 + 1, c0 + 1] * tx
    return a * (1.0 - ty) + b * ty


# ---- the search ----------------------------------------------------------------------------


@njit(cache=True)
def frontier_search(
    esdf,
    ox,
    oy,
    res,
    x0,
    y0,
    k0,
    cos_k,
    sin_k,
    forward,
    need,
    lat_res,
    stamp,
    mark,
    qx,
    qy,
    qk,
    qparent,
    qaction,
    qcost,
    gain,
    gain_max,
    min_gain,
    max_cost,
):
    """Breadth-first search over lattice poses from (x0, y0, heading k0); returns the
    state of the largest gain / (cost + 1) among poses of cost <= max_cost (the start
    excluded) with gain >= min_gain (-1: none) and the number of states. A forward move
    is kept when the map ESDF >= `need` every 5 cm along it (known free space only)."""
    h, w = esdf.shape
    n_head = cos_k.shape[0]
    lat_w = int(math.ceil(w * res / lat_res))
    lat_h = int(math.ceil(h * res / lat_res))
    qx[0], qy[0], qk[0], qparent[0], qaction[0], qcost[0] = x0, y0, k0, -1, -1, 0
    lc = int((x0 - ox) / lat_res)
    lr = int((y0 - oy) / lat_res)
    if lc < 0 or lr < 0 or lc >= lat_w or lr >= lat_h:
        return -1, 1
    stamp[(lr * lat_w + lc) * n_head + k0] = mark
    n_samples = max(1, int(math.ceil(forward / 0.05)))
    head, tail, best, best_score = 0, 1, -1, 0.0
    cap = qx.shape[0]
    while head < tail:
        i = head
        head += 1
        x, y, k, cost = qx[i], qy[i], qk[i], qcost[i]
        if best >= 0 and best_score * (cost + 1.0) >= gain_max:
            break  # no pose this far or farther can score higher
        if i > 0:
            g = gain[int(math.floor((y - oy) / res)), int(math.floor((x - ox) / res))]
            if g >= min_gain and g / (cost + 1.0) > best_score:
                best_score = g / (cost + 1.0)
                best = i
        if cost >= max_cost:
            continue
        for a in range(3):
            nx, ny, nk = x, y, k
            if a == 0:
                ok = True
                for j in range(1, n_samples + 1):
                    t = forward * j / n_samples
                    if _esdf_at(esdf, ox, oy, res, x + cos_k[k] * t, y + sin_k[k] * t) < need:
                        ok = False
                        break
                if not ok:
                    continue
                nx = x + cos_k[k] * forward
                ny = y + sin_k[k] * forward
            elif a == 1:
                nk = (k + 1) % n_head
            else:
                nk = (k - 1 + n_head) % n_head
            lc = int((nx - ox) / lat_res)
            lr = int((ny - oy) / lat_res)
            if lc < 0 or lr < 0 or lc >= lat_w or lr >= lat_h:
                continue
            s = (lr * lat_w + lc) * n_head + nk
            if stamp[s] == mark or tail >= cap:
                continue
            stamp[s] = mark
            qx[tail], qy[tail], qk[tail] = nx, ny, nk
            qparent[tail], qaction[tail], qcost[tail] = i, a, cost + 1
            tail += 1
    return best, tail


class _Workspace:
    """Search buffers shared by the process's frontier planners (they plan in turn)."""

    def __init__(self) -> None:
        self.size, self.cap, self.mark = 0, 0, 0

    def ensure(self, n_states: int, cap: int) -> None:
        if n_states > self.size:
            self.size, self.mark = n_states, 0
            self.stamp = np.zeros(n_states, np.int32)
        if cap > self.cap:
            self.cap = cap
            self.qx = np.empty(cap, np.float64)
            self.qy = np.empty(cap, np.float64)
            self.qk = np.empty(cap, np.int32)
            self.qparent = np.empty(cap, np.int32)
            self.qaction = np.empty(cap, np.int8)
            self.qcost = np.empty(cap, np.int32)


_WORK = _Workspace()
QUEUE_CAP = 2_000_000  # lattice states one search may visit (an office holds < 1e6)


def disc_sum(grid: np.ndarray, res: float, radius: float) -> np.ndarray:
    """The sum of `grid` over each cell's disc of `radius` (centre to centre)."""
    from scipy.signal import fftconvolve

    n = int(math.ceil(radius / res))
    d = np.arange(-n, n + 1)
    disc = (d[:, None] ** 2 + d[None, :] ** 2 <= (radius / res) ** 2 + 1e-9).astype(np.float64)
    return np.maximum(fftconvolve(grid, disc, mode="same"), 0.0)


# ---- the planner ---------------------------------------------------------------------------


class FrontierPolicy:
    """Frontier exploration with a coverage goal on the observed map (see module doc)."""

    name = "frontier"
    observation_config = ObservationConfig(prune=False)
    sensors = ("esdf_crop",)
    """the sensor images it reads with each graph observation (`SensedGraph.images`)"""

    def __init__(self, config: FrontierConfig | None = None) -> None:
        self.config = config or FrontierConfig()
        n_head = 2.0 * math.pi / TURN_RAD
        if abs(n_head - round(n_head)) > 1e-6:
            raise ValueError("the frontier planner needs a turn that divides 360 deg")
        self._n_head = int(round(n_head))
        self._size = int(round(2 * self.config.half_extent_m / self.config.cell_m))
        self.reset(0)

    def reset(self, seed: int) -> None:
        n = self._size
        self.esdf = np.full((n, n), UNKNOWN, np.float32)
        self.known = np.zeros((n, n), np.bool_)
        self.floor = np.zeros((n, n), np.bool_)  # observed floor from the places' discs
        self.owner = np.full((n, n), -1, np.int32)
        self._owner_d = np.full((n, n), np.inf, np.float32)
        self.covered = np.zeros((n, n), np.bool_)
        self._origin: tuple[float, float] | None = None  # set at the first pose
        self._sorted_ids = np.zeros(0, np.uint64)  # known places' ids, sorted
        self._sorted_index = np.zeros(0, np.int32)  # their index (order of discovery)
        self._place_target = np.zeros(0, np.bool_)  # by index: in a target-type room
        self._plan: list[int] = []
        self._plan_poses: list[tuple[float, float, int]] = []
        self._since_plan = 0
        self.pose = (0.0, 0.0, 0)

    # ---- each step ------------------------------------------------------------------------

    def act(self, obs: SensedGraph, rng: np.random.Generator, collided: bool = False) -> int:
        x, y, yaw = obs.pose
        if self._origin is None:  # the map around the start, headings on its lattice
            h = self.config.half_extent_m
            self._origin = (x - h, y - h)
            self._yaw0 = float(yaw)
            ang = yaw + TURN_RAD * np.arange(self._n_head)
            self._cos, self._sin = np.cos(ang), np.sin(ang)
        turns = math.remainder(yaw - self._yaw0, 2 * math.pi) / TURN_RAD
        k = int(round(turns)) % self._n_head
        if abs(turns - round(turns)) > 1e-3:
            raise ValueError(
                f"frontier: heading {yaw:.4f} rad is not a whole number of turns from the start"
            )
        self.pose = (float(x), float(y), k)
        self._integrate(obs, yaw)
        a = self._follow()
        if a is None or self._since_plan >= self.config.replan_every:
            self._replan()
            a = self._follow()
        self._since_plan += 1
        return self._fallback(obs) if a is None else a

    def _lookup(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(index of each known place id, -1 where unknown; whether it is known)."""
        n = self._sorted_ids.size
        if n == 0:
            return np.full(ids.size, -1, np.int32), np.zeros(ids.size, np.bool_)
        at = np.minimum(np.searchsorted(self._sorted_ids, ids), n - 1)
        hit = self._sorted_ids[at] == ids
        return np.where(hit, self._sorted_index[at], -1).astype(np.int32), hit

    def _integrate(self, obs: SensedGraph, yaw: float) -> None:
        """Add this step to the map: the crop, the new places and their rooms, coverage."""
        c, (ox, oy), res = self.config, self._origin, self.config.cell_m
        x, y, _ = self.pose
        crop = obs.images["esdf_crop"]
        stamp_crop(self.esdf, self.known, ox, oy, res, crop, c.crop_resolution_m, x, y, yaw)
        g = obs.graph
        f, layer, ids = g.features, g.node_layer, g.node_ids
        places = np.flatnonzero(layer == PLACES)
        _, known = self._lookup(ids[places])
        new = places[~known]
        if new.size:
            first = self._place_target.size
            idx = np.arange(first, first + new.size, dtype=np.int32)
            cs, sn = math.cos(yaw), math.sin(yaw)
            rel = f[new, :2].astype(np.float64)
            xy = np.stack(
                [x + cs * rel[:, 0] - sn * rel[:, 1], y + sn * rel[:, 0] + cs * rel[:, 1]], 1
            )
            self._place_target = np.concatenate([self._place_target, np.zeros(new.size, bool)])
            all_ids = np.concatenate([self._sorted_ids, ids[new]])
            all_index = np.concatenate([self._sorted_index, idx])
            order = np.argsort(all_ids, kind="stable")
            self._sorted_ids, self._sorted_index = all_ids[order], all_index[order]
            clear = f[new, F_ESDF].astype(np.float64)
            stamp_places(
                self.floor, self.owner, self._owner_d, ox, oy, res, xy, clear, idx, c.room_radius_m
            )
        src, dst = g.edge_index
        pr = (layer[src] == PLACES) & (layer[dst] == ROOMS)
        index, hit = self._lookup(ids[src[pr]])
        target_room = np.isin(f[dst[pr], F_CLASS], TARGET_ROOM_CLASS_IDS)
        self._place_target[index[hit]] = target_room[hit]
        cover_disc(self.covered, ox, oy, res, x, y, c.cover_radius_m)

    # ---- planning -------------------------------------------------------------------------

    def gain_m2(self) -> np.ndarray:
        """Per cell: uncovered observed target-room floor within the collection radius
        plus `frontier_m2` per frontier cell within it (m^2); zero outside the known box."""
        c = self.config
        need = c.robot_radius_m + c.clearance_margin_m
        seen = self.known | self.floor
        rows, cols = np.flatnonzero(seen.any(axis=1)), np.flatnonzero(seen.any(axis=0))
        gain = np.zeros(self.esdf.shape, np.float64)
        if rows.size == 0:
            return gain
        n = int(math.ceil(c.cover_radius_m / c.cell_m)) + 2
        r0, r1 = max(0, rows[0] - n), min(self._size, rows[-1] + n + 1)
        c0, c1 = max(0, cols[0] - n), min(self._size, cols[-1] + n + 1)
        box = (slice(r0, r1), slice(c0, c1))
        known, free = self.known[box], self.esdf[box] >= need
        in_target = np.concatenate([self._place_target, [False]])[self.owner[box]]
        floor = ((known & free) | (~known & self.floor[box])) & in_target & ~self.covered[box]
        unknown = ~known
        near = np.zeros_like(known)
        near[1:] |= unknown[:-1]
        near[:-1] |= unknown[1:]
        near[:, 1:] |= unknown[:, :-1]
        near[:, :-1] |= unknown[:, 1:]
        frontier = known & free & near
        g = floor * (c.cell_m * c.cell_m) + frontier * c.frontier_m2
        gain[box] = disc_sum(g.astype(np.float64), c.cell_m, c.cover_radius_m)
        return gain

    def _replan(self) -> None:
        c = self.config
        gain = self.gain_m2()
        x, y, k = self.pose
        lat_n = int(math.ceil(self._size * c.cell_m / c.lattice_m))
        _WORK.ensure(lat_n * lat_n * self._n_head, QUEUE_CAP)
        need = c.robot_radius_m + c.clearance_margin_m
        gmax = float(gain.max())
        plan: list[tuple[int, tuple[float, float, int]]] = []
        wk = _WORK
        for horizon, least in (
            (c.horizon, c.min_gain_m2),
            (NO_HORIZON, c.min_gain_m2),
            (NO_HORIZON, 1e-6),
        ):
            if gmax < least:
                continue  # no pose can promise that much: the search would find none
            wk.mark += 1
            goal, _ = frontier_search(
                self.esdf, *self._origin, c.cell_m, x, y, k, self._cos, self._sin,
                FORWARD_M, need, c.lattice_m, wk.stamp, wk.mark, wk.qx, wk.qy, wk.qk,
                wk.qparent, wk.qaction, wk.qcost, gain, gmax, least, horizon,
            )  # fmt: skip
            i = int(goal)
            while i > 0:
                pose = (float(wk.qx[i]), float(wk.qy[i]), int(wk.qk[i]))
                plan.append((int(wk.qaction[i]), pose))
                i = int(wk.qparent[i])
            if plan:
                break
        plan.reverse()
        self._plan = [a for a, _ in plan]
        self._plan_poses = [self.pose] + [p for _, p in plan[:-1]]
        self._since_plan = 0

    def _follow(self) -> int | None:
        """The next planned action if the robot is where the plan said it would be."""
        if not self._plan:
            return None
        px, py, pk = self._plan_poses[0]
        x, y, k = self.pose
        tol = self.config.pose_tolerance_m
        if pk != k or abs(px - x) > tol or abs(py - y) > tol:
            self._plan, self._plan_poses = [], []
            return None
        self._plan_poses.pop(0)
        return self._plan.pop(0)

    @staticmethod
    def _fallback(obs: SensedGraph) -> int:
        """Nothing worth going to on the map: forward when the action node ahead is in
        free space, else turn (a look around that reveals more)."""
        g = obs.graph
        if g.num_action_nodes and g.features[0, F_TRAVERSED] > 0.5:
            return Action.FORWARD
        return Action.TURN_LEFT
