"""`explorer`: the classical baseline, scripted on the graph observation alone.

Each step it plans on what the GNN sees, so it runs unchanged in both drivers:

1. a graph of the robot (one virtual node), the free action nodes (edge cost r_a), the
   places linked to them by action-layer edges (line of sight), and the place-place
   edges among observed places (edge cost = distance);
2. Dijkstra from the robot; a goal is the cheapest *unvisited* place (traversal flag 0),
   with places next to a target-type room (office, conference room: where targets are)
   made cheaper by `target_room_bonus_m`; a goal is kept until it is visited or no longer
   reachable, so the robot does not dither between equal choices;
3. it steers toward the first place on the path: turn until that place lies within
   `heading_tolerance_deg` ahead, then go forward; a blocked forward move (collision, or
   the forward action node not in free space) turns toward the freer side.

It needs the full observation graph (a pruned one only reaches 3 hops), hence its
`observation_config` has `prune=False`. It is also the expert of behaviour cloning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from dsg_node.observation import (
    F_CATEGORY,
    F_CLASS,
    F_ESDF,
    F_TRAVERSED,
    GraphObservation,
    ObservationConfig,
)
from dsgnav.actions import FORWARD_M, TURN_RAD, Action
from dsgnav.labels import TARGET_ROOM_CLASS_IDS
from dsgnav.layers import PLACES, ROOMS


@dataclass
class ExplorerConfig:
    """Tuning of the scripted explorer."""

    target_room_bonus_m: float = 6.0
    """Path-cost discount of places in target-type rooms (metres)."""
    heading_tolerance_deg: float = 20.0
    """Go forward when the waypoint is within this bearing of straight ahead."""
    reached_m: float = 1.0
    """A waypoint this close counts as reached: steer to the next one on the path."""
    escape_turns: int = 3
    """Turn steps toward the freer side after a collision."""
    look_around_turns: int = 45
    """With nothing unvisited in view, turn this many steps (45 x 8 deg = a full turn) to
    reveal more, then travel to the farthest reachable known place."""


class ExplorerPolicy:
    """Nearest-unvisited-place exploration on the graph observation (see module doc)."""

    name = "explorer"
    observation_config = ObservationConfig(prune=False)

    def __init__(self, config: ExplorerConfig | None = None) -> None:
        self.config = config or ExplorerConfig()
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._goal_id: int | None = None
        self._travel_id: int | None = None
        self._spin = 0
        self._escape = 0
        self._turn_dir = Action.TURN_LEFT

    def act(self, obs: GraphObservation, rng: np.random.Generator, collided: bool = False) -> int:
        cfg = self.config
        f = obs.features
        a = obs.num_action_nodes
        n = obs.num_nodes
        if a == 0:
            raise ValueError("explorer needs the action layer (no_action_layer is set)")
        cat = f[:, F_CATEGORY]
        src, dst = obs.edge_index
        xy = f[:, :2].astype(np.float64)
        # robot = virtual node n; free action nodes hang off it
        act_free = f[:a, F_TRAVERSED] > 0.5
        is_place = cat == PLACES
        keep = (src != dst) & (
            (is_place[src] & is_place[dst])
            | ((src < a) & is_place[dst] & act_free[np.minimum(src, a - 1)])
            | ((dst < a) & is_place[src] & act_free[np.minimum(dst, a - 1)])
        )
        s, d = src[keep], dst[keep]
        w = np.linalg.norm(xy[s] - xy[d], axis=1) + 1e-3
        robot = np.full(a, n)
        acts = np.arange(a)
        rows = np.concatenate([s, robot[act_free], acts[act_free]])
        cols = np.concatenate([d, acts[act_free], robot[act_free]])
        wts = np.concatenate([w, np.full(2 * int(act_free.sum()), 1.0)])
        g = csr_matrix((wts, (rows, cols)), shape=(n + 1, n + 1))
        dist, pred = dijkstra(g, directed=True, indices=n, return_predecessors=True)

        target_place = self._target_room_places(obs, is_place)
        unvisited = is_place & (f[:, F_TRAVERSED] < 0.5) & np.isfinite(dist[:n])
        goal = self._keep_goal(obs, unvisited, dist)
        if goal is None and unvisited.any():
            bearing_all = np.abs(np.degrees(np.arctan2(xy[:, 1], xy[:, 0])))
            turn_m = bearing_all / math.degrees(TURN_RAD) * FORWARD_M  # a turn costs a step
            cost = dist[:n] + turn_m - cfg.target_room_bonus_m * target_place
            cost = np.where(unvisited, cost, np.inf)
            goal = int(np.argmin(cost))
            self._goal_id = int(obs.node_ids[goal])
        if goal is not None:
            self._spin, self._travel_id = 0, None
        else:  # nothing unvisited in view: look around, then travel to the far end
            if self._spin < cfg.look_around_turns and self._travel_id is None:
                self._spin += 1
                return self._turn_dir
            goal = self._travel_goal(obs, is_place, dist, xy)
            if goal is None:
                return self._open_space(f, a, collided)
        if collided:  # bumped: turn toward the freer side for a few steps
            self._escape = cfg.escape_turns
            self._turn_dir = self._freer_side(f, a)
        if self._escape > 0:
            self._escape -= 1
            return self._turn_dir
        waypoint = self._first_waypoint(goal, pred, n, a, xy)
        bearing = math.degrees(math.atan2(xy[waypoint, 1], xy[waypoint, 0]))
        if abs(bearing) <= cfg.heading_tolerance_deg:
            return Action.FORWARD  # even if the node 1 m ahead is not free: the move slides
        if abs(bearing) < 120.0:  # behind the robot keep the turn: no left-right dither
            self._turn_dir = Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT
        return self._turn_dir

    # ---- helpers ------------------------------------------------------------------------

    def _target_room_places(self, obs: GraphObservation, is_place: np.ndarray) -> np.ndarray:
        """bool[N]: places with an edge to a room of a target type."""
        f = obs.features
        src, dst = obs.edge_index
        target_room = (f[:, F_CATEGORY] == ROOMS) & np.isin(f[:, F_CLASS], TARGET_ROOM_CLASS_IDS)
        out = np.zeros(obs.num_nodes, bool)
        out[dst[target_room[src] & is_place[dst]]] = True
        return out

    def _keep_goal(
        self, obs: GraphObservation, unvisited: np.ndarray, dist: np.ndarray
    ) -> int | None:
        if self._goal_id is None:
            return None
        hit = np.flatnonzero(obs.node_ids == np.uint64(self._goal_id))
        if hit.size and unvisited[hit[0]]:
            return int(hit[0])
        self._goal_id = None
        return None

    def _travel_goal(
        self, obs: GraphObservation, is_place: np.ndarray, dist: np.ndarray, xy: np.ndarray
    ) -> int | None:
        """The farthest reachable known place, kept until within 1 m of it."""
        n = obs.num_nodes
        if self._travel_id is not None:
            hit = np.flatnonzero(obs.node_ids == np.uint64(self._travel_id))
            if hit.size and np.isfinite(dist[hit[0]]) and np.hypot(*xy[hit[0]]) > 1.0:
                return int(hit[0])
            self._travel_id, self._spin = None, 0
            return None
        reach = is_place & np.isfinite(dist[:n])
        if not reach.any():
            return None
        goal = int(np.argmax(np.where(reach, dist[:n], -np.inf)))
        self._travel_id = int(obs.node_ids[goal])
        return goal

    def _first_waypoint(self, goal: int, pred: np.ndarray, n: int, a: int, xy: np.ndarray) -> int:
        """The first place on the path robot -> goal that is not yet reached."""
        path = [goal]
        while pred[path[-1]] >= 0 and pred[path[-1]] != n:
            path.append(int(pred[path[-1]]))
        path.reverse()  # robot-side first (action node, place, ..., goal)
        for node in path:
            if node >= n or node < a:  # the robot or an action node
                continue
            if np.hypot(*xy[node]) > self.config.reached_m:
                return node
        return goal

    @staticmethod
    def _freer_side(f: np.ndarray, a: int) -> int:
        """TURN_LEFT or TURN_RIGHT: the side whose action nodes have more clearance."""
        esdf = f[:a, F_ESDF]
        ang = 2 * np.pi * np.arange(a) / a
        left = esdf[(ang > 0) & (ang < np.pi)].sum()
        right = esdf[ang > np.pi].sum()
        return Action.TURN_LEFT if left >= right else Action.TURN_RIGHT

    def _open_space(self, f: np.ndarray, a: int, collided: bool) -> int:
        """Forward when the way ahead is clear, else turn toward the freer side."""
        if not collided and f[0, F_TRAVERSED] > 0.5 and f[0, F_ESDF] > 0.3:
            return Action.FORWARD
        self._turn_dir = self._freer_side(f, a)
        return self._turn_dir
