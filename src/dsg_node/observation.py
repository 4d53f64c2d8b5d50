"""The graph observation of each step (paper Sec. 3.2) and the config of every switch.

Per step: the observed DSG (from a `DsgSource`) minus mesh and building, positions in the
robot frame, plus the Action layer: `num_action_nodes` nodes evenly on a circle of radius
r_a around the robot, at bearings 2*pi*k/A for k = 0..A-1 (distinct: the authors' code
listed both 0 and 2*pi, so two of its nodes coincided). An action node k gets an edge to
a DSG node j when (1) k is in free space (ESDF > d_f), (2) j is within d_a of k in the x-y
plane, and (3) every Bresenham cell on the line k -> j has ESDF > d_f.

Node features, 10 columns (action nodes first, then DSG nodes in graph-row order):

    0-2  position relative to the robot, robot frame (x forward, y left, z up)
    3-5  bounding box dimensions (objects with a valid box; NULL otherwise)
    6    node category: 0 action, 2 object, 3 place, 4 room (= `node_layer`)
    7    semantic class id (dsgnav.labels; objects and rooms, 0 = unknown; NULL otherwise)
    8    traversal flag: DSG node 1 if the trajectory came within d_t (x-y) of it;
         action node 1 if it lies in free space (ESDF > d_f); 0 otherwise
    9    ESDF value: places their clearance, action nodes the ESDF at the node, objects 0,
         rooms NULL

Optional columns follow, in this order, each only when its `ObservationConfig` switch is
on (`num_features(config)` is the width; dsg_node.memory_features computes them):

    frontier          (`frontier_feature`) places: 1 if a neighbour place of the source
                      graph was not seen by the sensor, else 0
    entered           (`room_memory`) rooms: 1 once the place nearest the robot was one of
                      the room's
    visited fraction  (`room_memory`) rooms: traversed / observed places of the room

and every other node has NULL there. `room_links` adds room-room edges through the doors
(a place-place edge between two rooms' places) and `reveal_neighbours` reveals a visible
place's neighbour places; both leave the width as it is.

NULL is `NULL_VALUE` = -1.0 (finite: a GCN cannot take NaN; the authors' code mixed -1
and NaN). Bounding box dimensions and class ids are never negative, so -1 is unambiguous
there; for rooms' ESDF -1 reads as "no free space", the closest neutral meaning.

The observation noise of the paper's studies (node position SD, label corruption, delayed
rooms) is drawn once per episode from `numpy.random.default_rng(seed)`, so an episode's
observations depend only on (graph, free space, seed, config, poses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace, cell_of, line_free
from dsg_node.memory_features import RoomMemory, csr_with_room_links, frontier_places
from dsg_node.prune import assemble_observation_graph
from dsg_node.sources import DsgSource, RevealSource
from dsgnav.config import check_ranges, field_range, ranged
from dsgnav.labels import OBJECT_CLASS_IDS, ROOM_CLASS_IDS
from dsgnav.layers import ACTION, OBJECTS, PLACES, ROOMS

NUM_FEATURES = 10
F_POSITION = slice(0, 3)
F_BBOX = slice(3, 6)
F_CATEGORY = 6
F_CLASS = 7
F_TRAVERSED = 8
F_ESDF = 9
NULL_VALUE = -1.0
EXTRA_FEATURES = ("frontier", "entered", "visited_fraction")
"""The optional columns after the paper's 10, in their order (`extra_features`)."""
MAX_FEATURES = NUM_FEATURES + len(EXTRA_FEATURES)
OBSERVATION_VERSION = 2
"""The semantics of the graph observation built here (features, edges, reveal, noise).
Bump it whenever a change makes the same config give a different observation: every
cached run and evaluation of `dsgnav experiment` (whose cache keys include it) is then
stale. A new config field whose default keeps today's observation needs no bump.

Version 2 added the switches `reveal_neighbours`, `frontier_feature`, `room_memory` and
`room_links` (issue 27). All default off, which is version 1's observation bit for bit: a
version-1 checkpoint (its stored config has none of these fields) loads with the
defaults and meets the same 10-column observation it was trained on."""


@dataclass
class ObservationConfig:
    """Everything that shapes the graph observation (paper Sec. 3.2, 4 and the studies)."""

    reveal_fov_deg: float = ranged(90.0, gt=0, le=360)
    """Field of view of the simulated reveal (authors' code: 90; the cameras stay 60)."""
    occlusion_threshold: float = ranged(0.05, ge=0)
    """A reveal ray is blocked by a cell with ESDF <= this (metres)."""
    max_range: float = ranged(0.0, ge=0)
    """Reveal range limit in metres; 0 = unlimited (authors' code)."""
    num_action_nodes: int = ranged(8, ge=1, le=360)
    """Action-layer nodes, evenly on the circle, all distinct."""
    action_radius: float = ranged(1.0, gt=0)
    """r_a: radius of the Action layer circle (metres)."""
    free_threshold: float = ranged(0.1, ge=0)
    """d_f: a point is free space when its ESDF exceeds this (metres)."""
    action_edge_distance: float = ranged(1.0, gt=0)
    """d_a: an action node links DSG nodes within this x-y distance (metres)."""
    traversal_distance: float = ranged(2.0, ge=0)
    """d_t: a DSG node is traversed once the trajectory came within this (metres)."""
    hops: int = ranged(3, ge=1, le=64)
    """K: GCN layers of the policy = hops of the receptive field kept by pruning."""
    prune: bool = True
    """Emit only the K-hop field of the action nodes (exact; off with no_action_layer)."""
    no_hierarchy: bool = False
    """Places only: no objects, no rooms (study "No Hierarchy")."""
    no_memory: bool = False
    """Only what is visible now, and no traversal flag on DSG nodes ("No Memory")."""
    no_occlusion_check: bool = False
    """Action-layer edges without the free-space checks (1) and (3) ("No Occ. Check", the
    paper's Sec. 5.3); the reveal still checks occlusion."""
    no_action_layer: bool = False
    """No action nodes; the policy pools over the DSG nodes ("No Action Layer")."""
    position_noise_sd: float = ranged(0.0, ge=0)
    """SD (metres) of a per-node position offset, x, y and z, fixed per episode; everything
    the observation reads of a node's position uses it (features, action edges, traversal
    flag), the simulated reveal uses the true positions."""
    label_corruption: float = ranged(0.0, ge=0, le=1)
    """Fraction of objects and rooms whose class is replaced by another of the same kind."""
    delayed_rooms: float = ranged(0.0, ge=0, le=1)
    """A room appears once this fraction of its places was seen (paper: 0.5); 0 = at once."""
    reveal_neighbours: bool = False
    """The authors' code: a visible place's neighbour places (place-place edges of the
    source graph) are revealed too, as nodes only (not seen: no objects, no rooms)."""
    frontier_feature: bool = False
    """One more column: places 1 when a neighbour place was not seen by the sensor
    (unrevealed or only revealed as a neighbour), else 0; other nodes NULL."""
    room_memory: bool = False
    """Two more columns on rooms: entered (1 once the place nearest the robot was one of
    the room's) and the traversed fraction of its observed places; other nodes NULL."""
    room_links: bool = False
    """Room-room edges between rooms joined by a place-place edge (a door), so action nodes
    reach rooms beyond the current one in a few hops; normalised and pruned as any edge."""

    def __post_init__(self) -> None:
        check_ranges(self)  # the fields' ranges (`ranged`), also what `check_override` uses


def extra_features(config: ObservationConfig) -> tuple[str, ...]:
    """The optional columns `config` switches on, in their order after the paper's 10."""
    on = {
        "frontier": config.frontier_feature,
        "entered": config.room_memory,
        "visited_fraction": config.room_memory,
    }
    return tuple(name for name in EXTRA_FEATURES if on[name])


def num_features(config: ObservationConfig) -> int:
    """Node feature width of the observations `config` gives (the paper's: 10)."""
    return NUM_FEATURES + len(extra_features(config))


OBS_FLAGS = {
    "no_hierarchy": "places only: no objects or rooms (No Hierarchy)",
    "no_memory": "only what is visible now, no visited flag (No Memory)",
    "no_occlusion_check": "action-layer edges without free-space checks (No Occ. Check)",
    "no_action_layer": "no action nodes (No Action Layer; needs a mean_pool policy)",
}
"""The switches of the paper's ablations, as `ObservationConfig` fields: name -> what it does."""
OBS_VALUES = {
    "position_noise_sd": "per-node position noise SD, m (noise study: 0.5 .. 2)",
    "label_corruption": "fraction of object/room labels corrupted (0 .. 1)",
    "delayed_rooms": "a room appears once this fraction of its places was seen (paper: 0.5)",
    "reveal_fov_deg": "reveal field of view, deg (default 90)",
    "max_range": "reveal range limit, m (0 = none)",
}
"""The noise and reveal settings of the paper's studies: name -> what it does (its range
is the `ObservationConfig` field's)."""


def check_override(name: str, value: object) -> None:
    """One observation override of a command line or an experiment row, checked where it
    is given (ObservationConfig would take a negative noise SD or range as a silent no-op):
    ValueError naming what is wrong, without the name (the caller says which flag or key)."""
    if name in OBS_FLAGS:
        if not isinstance(value, bool):
            raise ValueError(f"expected true/false, got {value!r}")
        return
    if name not in OBS_VALUES:
        raise ValueError(f"unknown (known: {', '.join([*OBS_FLAGS, *OBS_VALUES])})")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"expected a number, got {value!r}")
    rng = field_range(ObservationConfig, name)
    problem = rng.problem(value) if rng is not None else None
    if problem:
        raise ValueError(problem)


@dataclass
class GraphObservation:
    """One step's graph observation (docs/interfaces.md; the ROS message mirrors it)."""

    features: np.ndarray  # float32[N, F]: F = num_features(config), 10 by default
    edge_index: np.ndarray  # int64[2, E] row 0 source j, row 1 target i; self loops included
    edge_weight: np.ndarray  # float32[E] full-graph GCN coefficients
    num_action_nodes: int
    node_layer: np.ndarray  # uint8[N]
    node_ids: np.ndarray  # uint64[N]
    step: int
    pruned: bool
    full_num_nodes: int = 0  # nodes / directed edges (self loops included) before pruning;
    full_num_edges: int = 0  # 0 = unknown (e.g. an observation read from a message without)

    @property
    def num_nodes(self) -> int:
        return int(self.features.shape[0])

    def check(self, num_features: int | None = None) -> None:
        """Raise ValueError when the observation breaks the contract; `num_features`: the
        width its config gives (None: any width a config can give, 10 to MAX_FEATURES)."""
        n = self.num_nodes
        f = self.features.shape[1] if self.features.ndim == 2 else -1
        ok = f == num_features if num_features is not None else NUM_FEATURES <= f <= MAX_FEATURES
        if self.features.shape != (n, f) or not ok or self.features.dtype != np.float32:
            want = num_features if num_features is not None else f"{NUM_FEATURES}..{MAX_FEATURES}"
            raise ValueError(f"features must be float32[N, {want}], got {self.features.shape}")
        if not np.isfinite(self.features).all():
            raise ValueError("features must be finite")
        ei = self.edge_index
        if ei.ndim != 2 or ei.shape[0] != 2 or ei.dtype != np.int64:
            raise ValueError("edge_index must be int64[2, E]")
        if ei.size and (ei.min() < 0 or ei.max() >= n):
            raise ValueError("edge_index out of range")
        if self.edge_weight.shape != (ei.shape[1],) or not np.isfinite(self.edge_weight).all():
            raise ValueError("edge_weight must be finite float32[E]")
        loops = ei[0] == ei[1]
        if np.unique(ei[1, loops]).size != n:
            raise ValueError("every node needs its explicit self loop")
        if self.node_layer.shape != (n,) or self.node_ids.shape != (n,):
            raise ValueError("node_layer and node_ids must have one entry per node")
        a = self.num_action_nodes
        if not np.all(self.node_layer[:a] == ACTION) or np.any(self.node_layer[a:] == ACTION):
            raise ValueError("action nodes must come first")


@njit(cache=True)
def _mark_traversed(pos_xy, rx, ry, d_t, traversed):
    d2 = d_t * d_t
    for i in range(pos_xy.shape[0]):
        dx = pos_xy[i, 0] - rx
        dy = pos_xy[i, 1] - ry
        if dx * dx + dy * dy <= d2:
            traversed[i] = True


@njit(cache=True)
def observed_selection(observed, layer_ok):
    """(sel, local): the observed nodes of the kept layers in node order, and each node's
    index among them (-1 for the rest)."""
    n = observed.shape[0]
    local = np.full(n, -1, np.int64)
    count = 0
    for i in range(n):
        if observed[i] and layer_ok[i]:
            local[i] = count
            count += 1
    sel = np.empty(count, np.int64)
    for i in range(n):
        if local[i] >= 0:
            sel[local[i]] = i
    return sel, local


@njit(cache=True)
def action_positions(x, y, c, s, act_local):
    """float64[A, 2]: the action nodes' map positions around the robot (x, y, yaw)."""
    out = np.empty((act_local.shape[0], 2))
    for k in range(act_local.shape[0]):
        out[k, 0] = x + c * act_local[k, 0] - s * act_local[k, 1]
        out[k, 1] = y + s * act_local[k, 0] + c * act_local[k, 1]
    return out


@njit(cache=True)
def node_features(
    keep,
    a,
    sel,
    static,
    positions,
    x,
    y,
    z,
    c,
    s,
    traversed,
    memory,
    act_static,
    act_free,
    act_dist,
    graph_layer,
    graph_ids,
):
    """The kept nodes' features float32[M, F] (action nodes first: their static row, free
    flag and distance; then each DSG node's static row with its position in the robot
    frame and, with memory, its traversed flag), their layers, ids and graph rows."""
    m, width = keep.shape[0], static.shape[1]
    feats = np.empty((m, width), np.float32)
    layer = np.empty(m, np.uint8)
    ids = np.zeros(m, np.uint64)
    rows = np.empty(m - a, np.int64)
    for k in range(a):
        feats[k] = act_static[k]
        feats[k, F_TRAVERSED] = 1.0 if act_free[k] else 0.0
        feats[k, F_ESDF] = act_dist[k]
        layer[k] = ACTION
    for j in range(m - a):
        r = sel[keep[a + j] - a]
        rows[j] = r
        i = a + j
        feats[i] = static[r]
        r0, r1, r2 = positions[r, 0] - x, positions[r, 1] - y, positions[r, 2] - z
        feats[i, 0] = c * r0 + s * r1
        feats[i, 1] = -s * r0 + c * r1
        feats[i, 2] = r2
        if memory:
            feats[i, F_TRAVERSED] = 1.0 if traversed[r] else 0.0
        layer[i] = graph_layer[r]
        ids[i] = graph_ids[r]
    return feats, layer, ids, rows


@njit(cache=True)
def action_layer_edges(esdf, res, ox, oy, act_xy, act_free, sel, pos_xy, d_a, d_f, check_free):
    """Action-layer edges (k, s): action node k -> DSG node sel[s], the paper's three rules
    (with `check_free` off only the distance rule)."""
    a_count = act_xy.shape[0]
    src = np.empty(a_count * sel.shape[0], dtype=np.int64)
    dst = np.empty(a_count * sel.shape[0], dtype=np.int64)
    n = 0
    d2 = d_a * d_a
    for k in range(a_count):
        if check_free and not act_free[k]:
            continue
        ra, ca = cell_of(act_xy[k, 0], act_xy[k, 1], res, ox, oy)
        for s in range(sel.shape[0]):
            j = sel[s]
            dx = pos_xy[j, 0] - act_xy[k, 0]
            dy = pos_xy[j, 1] - act_xy[k, 1]
            if dx * dx + dy * dy > d2:
                continue
            if check_free:
                rj, cj = cell_of(pos_xy[j, 0], pos_xy[j, 1], res, ox, oy)
                if not line_free(esdf, ra, ca, rj, cj, d_f):
                    continue
            src[n] = k
            dst[n] = s
            n += 1
    return src[:n], dst[:n]


class ObservationBuilder:
    """Episode-level builder: `reset(...)` once, then `observe(x, y, yaw)` every step.

    Used unchanged by the in-process environment and by the ROS node, so it is a pure
    function of (source graph, free space, seed, config, poses so far).
    """

    def __init__(self, config: ObservationConfig | None = None):
        self.config = config or ObservationConfig()
        self.source: DsgSource | None = None

    # ---- episode ------------------------------------------------------------------------

    def reset(
        self,
        source: SceneGraph | DsgSource,
        free_space: EsdfFreeSpace,
        seed: int,
        config: ObservationConfig | None = None,
    ) -> None:
        """Start an episode. A bare `SceneGraph` is revealed as the paper's simulated DSG."""
        if config is not None:
            self.config = config
        cfg = self.config
        if isinstance(source, SceneGraph):
            source = RevealSource(
                source,
                free_space,
                fov_deg=cfg.reveal_fov_deg,
                occlusion_threshold=cfg.occlusion_threshold,
                max_range=cfg.max_range,
                memory=not cfg.no_memory,
                delayed_rooms=cfg.delayed_rooms,
                reveal_neighbours=cfg.reveal_neighbours,
            )
        source.reset()
        self.source = source
        self.free_space = free_space
        self.seed = int(seed)
        self.step = 0
        self.trajectory: list[tuple[float, float]] = []
        a = 0 if cfg.no_action_layer else cfg.num_action_nodes
        self.num_action = a
        angles = 2.0 * np.pi * np.arange(a) / max(a, 1)
        self._act_local = np.stack(
            [cfg.action_radius * np.cos(angles), cfg.action_radius * np.sin(angles)], axis=1
        )
        self._width = num_features(cfg)
        extra = extra_features(cfg)
        self._col = {name: NUM_FEATURES + k for k, name in enumerate(extra)}
        self._rooms = RoomMemory() if cfg.room_memory else None
        self._act_static = np.full((a, self._width), NULL_VALUE, dtype=np.float32)
        self._act_static[:, 0:2] = self._act_local
        self._act_static[:, 2] = 0.0
        self._act_static[:, F_CATEGORY] = ACTION
        self._prune = cfg.prune and a > 0
        self._rng = np.random.default_rng(self.seed)
        self._noise_ids = np.zeros(0, dtype=np.uint64)
        self._noise_off = np.zeros((0, 3))
        self._noise_uni = np.zeros((0, 2))
        self._bind_graph()

    def _bind_graph(self) -> None:
        """Per-graph arrays: noise draws, static features, adjacency (again on a new snapshot)."""
        cfg = self.config
        g = self.source.graph
        self._version = self.source.version
        n = g.num_nodes
        offsets, corrupt, pick = self._node_noise(g.ids)
        offsets = offsets * cfg.position_noise_sd
        corrupt = corrupt < cfg.label_corruption
        self.positions = g.position + offsets
        self._pos_xy = np.ascontiguousarray(self.positions[:, :2])
        semantic = g.semantic.astype(np.int64)
        for layer, ids in ((OBJECTS, OBJECT_CLASS_IDS), (ROOMS, ROOM_CLASS_IDS)):
            rows = np.flatnonzero((g.layer == layer) & corrupt)
            ids = np.asarray(ids)
            for r, u in zip(rows, pick[rows], strict=True):
                others = ids[ids != semantic[r]]
                semantic[r] = others[int(u * others.size)]
        self.semantic = semantic
        static = np.full((n, self._width), NULL_VALUE, dtype=np.float32)
        static[:, F_CATEGORY] = g.layer
        is_obj = g.layer == OBJECTS
        box = np.where(np.isfinite(g.bbox), g.bbox, NULL_VALUE)
        static[is_obj, F_BBOX] = box[is_obj]
        has_class = is_obj | (g.layer == ROOMS)
        static[has_class, F_CLASS] = semantic[has_class]
        static[:, F_TRAVERSED] = 0.0
        is_place = g.layer == PLACES
        clear = np.where(np.isfinite(g.clearance), g.clearance, NULL_VALUE)
        static[is_place, F_ESDF] = clear[is_place]
        static[is_obj, F_ESDF] = 0.0
        self._static = static
        kept = (PLACES,) if cfg.no_hierarchy else (OBJECTS, PLACES, ROOMS)
        self._layer_ok = np.isin(g.layer, kept)
        self._indptr, self._indices = csr_with_room_links(g) if cfg.room_links else g.csr()
        self.traversed = np.zeros(n, dtype=np.bool_)
        for x, y in self.trajectory:
            _mark_traversed(self._pos_xy, x, y, cfg.traversal_distance, self.traversed)
        self._is_place = is_place
        if self._rooms is not None:
            self._rooms.bind(g, self._pos_xy)

    def _node_noise(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-node noise draws (position offset, corruption and pick uniforms), fixed per
        node id for the episode: a node keeps its draws across live snapshots, a new node
        gets fresh ones from the episode's generator."""
        known = self._noise_ids
        pos = np.searchsorted(known, ids)
        hit = pos < known.size
        hit[hit] = known[pos[hit]] == ids[hit]
        fresh = ids[~hit]
        if fresh.size:
            off = self._rng.normal(0.0, 1.0, size=(fresh.size, 3))
            uni = self._rng.random((fresh.size, 2))
            all_ids = np.concatenate([known, fresh])
            order = np.argsort(all_ids, kind="stable")
            self._noise_ids = all_ids[order]
            self._noise_off = np.concatenate([self._noise_off, off])[order]
            self._noise_uni = np.concatenate([self._noise_uni, uni])[order]
        at = np.searchsorted(self._noise_ids, ids)
        return self._noise_off[at], self._noise_uni[at, 0], self._noise_uni[at, 1]

    # ---- step ---------------------------------------------------------------------------

    def observe(self, x: float, y: float, yaw: float, z: float = 0.0) -> GraphObservation:
        """The graph observation at robot pose (x, y, yaw); z is the robot frame's height."""
        cfg = self.config
        if self.source.version != self._version:
            self._bind_graph()
        observed = self.source.update(x, y, yaw)
        self.trajectory.append((float(x), float(y)))
        _mark_traversed(self._pos_xy, x, y, cfg.traversal_distance, self.traversed)
        if self._rooms is not None:
            self._rooms.enter(x, y, memory=not cfg.no_memory)
        sel, local = observed_selection(observed, self._layer_ok)
        a = self.num_action
        c, s = math.cos(yaw), math.sin(yaw)
        fs = self.free_space
        act_xy = action_positions(float(x), float(y), c, s, self._act_local)
        act_dist = fs.distance(act_xy)
        act_free = act_dist > np.float32(cfg.free_threshold)
        src, dst = action_layer_edges(
            fs.esdf,
            fs.resolution,
            fs.origin[0],
            fs.origin[1],
            act_xy,
            act_free,
            sel,
            self._pos_xy,
            cfg.action_edge_distance,
            cfg.free_threshold,
            not cfg.no_occlusion_check,
        )
        keep, edge_index, edge_weight, full_edges = assemble_observation_graph(
            sel, local, self._indptr, self._indices, a, src, dst, cfg.hops, self._prune
        )
        g = self.source.graph
        feats, layer, ids, rows = node_features(
            keep, a, sel, self._static, self.positions, float(x), float(y), float(z), c, s,
            self.traversed, not cfg.no_memory, self._act_static, act_free, act_dist,
            g.layer, g.ids,
        )  # fmt: skip
        if self._col:
            self._memory_columns(feats[a:], rows, observed)
        obs = GraphObservation(
            features=feats,
            edge_index=edge_index,
            edge_weight=edge_weight,
            num_action_nodes=a,
            node_layer=layer,
            node_ids=ids,
            step=self.step,
            pruned=self._prune,
            full_num_nodes=a + sel.size,
            full_num_edges=int(full_edges),
        )
        self.step += 1
        return obs

    def _memory_columns(self, dsg: np.ndarray, rows: np.ndarray, observed: np.ndarray) -> None:
        """The optional columns of the DSG nodes `rows` (dsg_node.memory_features), from
        the full observed graph, so that pruning does not change them."""
        g = self.source.graph
        if "frontier" in self._col:
            seen = getattr(self.source, "seen_places", None)
            seen = seen() if seen is not None else observed & self._is_place
            place = self._is_place[rows]
            dsg[place, self._col["frontier"]] = frontier_places(g, seen)[rows[place]]
        if self._rooms is not None:
            room = g.layer[rows] == ROOMS
            traversed = self.traversed if not self.config.no_memory else np.zeros_like(observed)
            fraction = self._rooms.visited_fraction(observed, traversed)
            dsg[room, self._col["entered"]] = self._rooms.entered[rows[room]]
            dsg[room, self._col["visited_fraction"]] = fraction[rows[room]]
