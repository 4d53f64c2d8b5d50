"""Scenes by name: the paper's seven offices and any `gen-<seed>` office, with geometry.

`load_scene(name)` generates the floor plan (`sim_node.layout`), rasterises it at 0.1 m,
and derives what every consumer needs: the occupancy of the robot's vertical profile
(0.475-0.925 m), its signed ESDF slice, the free space the capsule can reach, the
ground-truth places and, lazily, the spark_dsg scene graph. Deterministic from the name
and cached per process.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

import dsgnav
import sim_node
from dsgnav.cache import disk_cached
from dsgnav.labels import CLASS_IDS, TARGET_ROOM_CLASSES
from sim_node import layout as lay_mod
from sim_node.layout import CEILING_M, CELL_M, GENERATOR_VERSION, GENERATORS, WALL

# The paper's environments: floor areas in m^2 (train 1-4, test 5-7).
OFFICE_AREAS_M2 = {1: 818.0, 2: 844.0, 3: 1167.0, 4: 1059.0, 5: 1407.0, 6: 1882.0, 7: 1567.0}
TRAIN_SCENES = ("office-1", "office-2", "office-3", "office-4")
TEST_SCENES = ("office-5", "office-6", "office-7")
GEN_AREA_RANGE_M2 = (800.0, 1900.0)

PROFILE_Z = lay_mod.ROBOT_PROFILE_Z  # the robot's vertical profile: what the ESDF slice holds
ROBOT_RADIUS = lay_mod.ROBOT_RADIUS_M
MARGIN = 3  # occupied cells outside the outer walls
PLACE_SPACING = 1.2
PLACE_MIN_CLEARANCE = 0.3
PLACE_EDGE_RADIUS = 1.75
DOOR_PLACE_DEPTH = 0.55


OFFICE_STREAM = 0x0FF1CE
"""Version 2+ draws office-N from the key (N, OFFICE_STREAM): a stream no gen-<seed> shares."""


@dataclass(frozen=True)
class SceneSpec:
    """What a scene name means under one generator version: its seed key and floor area."""

    name: str
    seed: int
    area_m2: float
    split: str  # "train", "test" or "gen"
    generator: int = GENERATOR_VERSION
    key: tuple[int, ...] = ()
    """entropy of every draw of the generator (`sim_node.layout.generate_layout`)"""


_NAME = re.compile(r"^(office-([1-7])|gen-(-?\d+))$")
_RANGE = re.compile(r"^gen-(-?\d+)\.\.(?:gen-)?(-?\d+)$")
MAX_RANGE = 100_000
"""the most scenes one `gen-A..gen-B` range may name"""


def expand_scene_names(names: str | tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """Scene names with `gen-A..gen-B` ranges (inclusive, also `gen-A..B`) spelled out, in
    order; other names pass as they are (check them with `parse_scene_name`). A config can
    so name the 1,000 generated training offices in one line."""
    out: list[str] = []
    for name in [names] if isinstance(names, str) else names:
        m = _RANGE.match(str(name).strip())
        if m is None:
            out.append(str(name).strip())
            continue
        lo, hi = int(m.group(1)), int(m.group(2))
        if hi < lo or hi - lo >= MAX_RANGE:
            raise ValueError(
                f"scene range {name!r}: need gen-A..gen-B with A <= B, at most {MAX_RANGE:,} scenes"
            )
        out.extend(f"gen-{k}" for k in range(lo, hi + 1))
    return tuple(out)


def check_generator(generator: int) -> int:
    """A known generator version, or ValueError naming the known ones."""
    if generator not in GENERATORS:
        known = ", ".join(str(v) for v in GENERATORS)
        raise ValueError(f"generator version {generator!r} is unknown (known: {known})")
    return int(generator)


def parse_scene_name(name: str, generator: int = GENERATOR_VERSION) -> SceneSpec:
    """The one scene-name parser: `office-1`..`office-7` or `gen-<int>`, under a version.

    Version 1 drew office-N from generator seed 1000 + N, the same stream as gen-<1000+N>
    (so gen-1005 was a near-copy of office-5); version 2 draws the offices from their own.
    """
    check_generator(generator)
    m = _NAME.match(str(name))
    if m is None:
        raise ValueError(f"unknown scene {name!r}: expected office-1..office-7 or gen-<int>")
    if m.group(2):
        k = int(m.group(2))
        split = "train" if k <= 4 else "test"
        key = (1000 + k,) if generator == 1 else (k, OFFICE_STREAM)
        return SceneSpec(name, key[0], OFFICE_AREAS_M2[k], split, generator, key)
    seed = int(m.group(3))
    lo, hi = GEN_AREA_RANGE_M2
    rng = np.random.default_rng([abs(seed), 7, int(seed < 0)])
    area = float(rng.uniform(lo + 0.03 * lo, hi - 0.03 * hi))
    return SceneSpec(name, seed % (2**31), area, "gen", generator, (seed % (2**31),))


@dataclass(frozen=True)
class SceneRoom:
    """A room: axis-aligned interior box in metres, semantic class."""

    index: int
    kind: str
    label: int
    x0: float
    y0: float
    x1: float
    y1: float
    is_target: bool

    @property
    def centroid(self) -> tuple[float, float]:
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Which points (half-open box) lie in this room."""
        xy = np.atleast_2d(xy)
        return (
            (xy[:, 0] >= self.x0)
            & (xy[:, 0] < self.x1)
            & (xy[:, 1] >= self.y0)
            & (xy[:, 1] < self.y1)
        )


@dataclass(frozen=True)
class SceneObject:
    """A furniture object: 3D axis-aligned box in metres, semantic class, its room."""

    index: int
    kind: str
    label: int
    room: int
    box_min: tuple[float, float, float]
    box_max: tuple[float, float, float]

    @property
    def center(self) -> tuple[float, float, float]:
        return tuple(0.5 * (a + b) for a, b in zip(self.box_min, self.box_max, strict=True))


@dataclass(eq=False)
class Scene:
    """One office world: rooms, objects, profile occupancy, ESDF, reachable space, places."""

    name: str
    generator: int  # office generator version (sim_node.layout.GENERATORS)
    rooms: list[SceneRoom]
    objects: list[SceneObject]
    doors: list[tuple[float, float, float, float]]
    floor_area_m2: float
    occupancy: np.ndarray  # bool[H, W], the robot's vertical profile
    esdf: np.ndarray  # float32[H, W], metres, negative inside obstacles
    resolution: float
    origin: tuple[float, float]
    room_map: np.ndarray  # int16[H, W], room index, -1 for walls, doors and outside
    reachable: np.ndarray  # bool[H, W], cells the capsule centre can reach
    blocks: np.ndarray  # int32[H, W] for the raycaster: 0 free, 1 wall, 2 + k object k
    block_z: np.ndarray  # float32[K + 2, 2] z range per block id
    place_xy: np.ndarray  # float64[P, 2]
    place_distance: np.ndarray  # float64[P]
    place_room: np.ndarray  # int64[P]
    place_edges: np.ndarray  # int64[E, 2]
    place_edge_weight: np.ndarray  # float64[E]
    object_place: np.ndarray  # int64[K], nearest place of each object
    _dsg_cache: dict = field(default_factory=dict, repr=False)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(row, col) int indices of map-frame points."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        c = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        r = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return np.stack([r, c], axis=1)

    def cell_centers(self, rc: np.ndarray) -> np.ndarray:
        """Map-frame x, y of cell centres for (row, col) rows."""
        rc = np.atleast_2d(rc)
        return np.stack(
            [
                self.origin[0] + (rc[:, 1] + 0.5) * self.resolution,
                self.origin[1] + (rc[:, 0] + 0.5) * self.resolution,
            ],
            axis=1,
        )

    def room_of(self, xy: np.ndarray) -> np.ndarray:
        """Room index of each point (-1 outside every room)."""
        rc = self.world_to_cell(xy)
        h, w = self.room_map.shape
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
        out = np.full(len(rc), -1, dtype=np.int64)
        out[ok] = self.room_map[rc[ok, 0], rc[ok, 1]]
        return out

    @property
    def target_room_ids(self) -> list[int]:
        return [r.index for r in self.rooms if r.is_target]

    def gt_dsg(self):
        """The ground-truth spark_dsg DynamicSceneGraph (built once, then copied)."""
        from sim_node.gt_dsg import build_gt_dsg

        if "graph" not in self._dsg_cache:
            self._dsg_cache["graph"] = build_gt_dsg(self)
        return self._dsg_cache["graph"].clone()

    def gt_dsg_binary(self) -> bytes:
        """spark_dsg binary of the ground-truth DSG (what DsgUpdate carries), cached."""
        if "binary" not in self._dsg_cache:
            self._dsg_cache["binary"] = bytes(self.gt_dsg().to_binary(include_mesh=False))
        return self._dsg_cache["binary"]


def _rasterise(lay: lay_mod.Layout):
    """Wall/free grid, room map, profile occupancy and raycast blocks of a layout."""
    off = WALL + MARGIN
    h, w = lay.height + 2 * off, lay.width + 2 * off
    room_map = np.full((h, w), -1, dtype=np.int16)
    walls = np.ones((h, w), dtype=bool)
    for r in lay.rooms:
        room_map[r.y0 + off : r.y1 + off, r.x0 + off : r.x1 + off] = r.index
        walls[r.y0 + off : r.y1 + off, r.x0 + off : r.x1 + off] = False
    for d in lay.doors:
        walls[d.y0 + off : d.y1 + off, d.x0 + off : d.x1 + off] = False
    origin = (-off * CELL_M, -off * CELL_M)
    occupancy = walls.copy()
    blocks = np.where(walls, 1, 0).astype(np.int32)
    block_z = np.zeros((len(lay.boxes) + 2, 2), dtype=np.float32)
    block_z[1] = (0.0, CEILING_M)
    for k, b in enumerate(lay.boxes):
        c0 = int(np.floor((b.x0 - origin[0]) / CELL_M + 1e-6))
        c1 = int(np.ceil((b.x1 - origin[0]) / CELL_M - 1e-6))
        r0 = int(np.floor((b.y0 - origin[1]) / CELL_M + 1e-6))
        r1 = int(np.ceil((b.y1 - origin[1]) / CELL_M - 1e-6))
        blocks[r0:r1, c0:c1] = np.where(blocks[r0:r1, c0:c1] == 1, 1, 2 + k)
        block_z[2 + k] = (b.z0, b.z1)
        if b.z0 < PROFILE_Z[1] and b.z1 > PROFILE_Z[0]:
            occupancy[r0:r1, c0:c1] = True
    return room_map, occupancy, blocks, block_z, origin


def signed_esdf(occupancy: np.ndarray, resolution: float) -> np.ndarray:
    """Signed distance to the occupied/free boundary: positive free, negative inside.

    The boundary lies half a cell from the centre of a boundary cell, hence the -0.5.
    """
    out = ndimage.distance_transform_edt(~occupancy) - 0.5
    inside = ndimage.distance_transform_edt(occupancy) - 0.5
    return np.where(occupancy, -inside, out).astype(np.float32) * np.float32(resolution)


def _places(scene_rooms, doors_px, esdf, reachable, room_map, origin, res):
    """Places: a grid per room plus a pair at each door, kept where the robot fits."""
    from sim_node.physics import esdf_at, segments_clearance

    pts, rooms = [], []
    for r in scene_rooms:
        w, d = r.x1 - r.x0, r.y1 - r.y0
        nu = max(1, int(round((w - 0.7) / PLACE_SPACING)) + 1)
        nv = max(1, int(round((d - 0.7) / PLACE_SPACING)) + 1)
        us = np.linspace(r.x0 + 0.35, r.x1 - 0.35, nu) if nu > 1 else np.array([r.centroid[0]])
        vs = np.linspace(r.y0 + 0.35, r.y1 - 0.35, nv) if nv > 1 else np.array([r.centroid[1]])
        g = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
        pts.append(g)
        rooms.append(np.full(len(g), r.index))
    door_pts = []
    for x0, y0, x1, y1, _a, _b in doors_px:
        # nudged to a cell centre so that no place sits on a boundary between two rooms
        cx, cy = 0.5 * (x0 + x1) + 0.5 * res, 0.5 * (y0 + y1) + 0.5 * res
        horizontal = (y1 - y0) < (x1 - x0)
        for side in (-1.0, 1.0):
            if horizontal:
                p = (cx, (y0 if side < 0 else y1) + side * DOOR_PLACE_DEPTH)
            else:
                p = ((x0 if side < 0 else x1) + side * DOOR_PLACE_DEPTH, cy)
            door_pts.append(p)
    door_xy = np.array(door_pts, dtype=np.float64).reshape(-1, 2)
    grid_xy = np.concatenate(pts)
    grid_room = np.concatenate(rooms)
    if len(door_xy):  # drop grid places crowding a door place
        from scipy.spatial import cKDTree

        dd, _ = cKDTree(door_xy).query(grid_xy)
        keep = dd > 0.6
        grid_xy, grid_room = grid_xy[keep], grid_room[keep]
    xy = np.concatenate([door_xy, grid_xy])
    h, w = esdf.shape
    rc = np.floor((xy - np.array(origin)) / res).astype(np.int64)[:, ::-1]
    ok = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
    room = np.full(len(xy), -1, dtype=np.int64)
    room[ok] = room_map[rc[ok, 0], rc[ok, 1]]
    dist = np.array([esdf_at(esdf, origin[0], origin[1], res, p[0], p[1]) for p in xy])
    good = ok & (room >= 0) & (dist >= PLACE_MIN_CLEARANCE)
    good[ok] &= reachable[rc[ok, 0], rc[ok, 1]]
    xy, dist, room = xy[good], dist[good], room[good]
    from scipy.spatial import cKDTree

    pairs = np.array(sorted(cKDTree(xy).query_pairs(PLACE_EDGE_RADIUS)), dtype=np.int64)
    pairs = pairs.reshape(-1, 2)
    clear = segments_clearance(
        esdf, origin[0], origin[1], res, xy[pairs[:, 0]], xy[pairs[:, 1]], 0.5 * res
    )
    keep = clear >= ROBOT_RADIUS
    return xy, dist, room, pairs[keep], clear[keep]


@functools.lru_cache(maxsize=64)
def load_scene(name: str, generator: int = GENERATOR_VERSION) -> Scene:
    """The scene called `name` under a generator version (see `parse_scene_name`);
    deterministic, cached in the process and on disk (`dsgnav.cache`: built once per
    version of the code)."""
    spec = parse_scene_name(name, generator)  # an unknown name fails before any cache

    def build() -> Scene:
        return _build_scene(name, spec)

    return disk_cached("scene", f"{name}.v{spec.generator}", build, code=(sim_node, dsgnav))


def _build_scene(name: str, spec: SceneSpec) -> Scene:
    lay = lay_mod.generate_layout(spec.key, spec.area_m2, GENERATORS[spec.generator])
    room_map, occupancy, blocks, block_z, origin = _rasterise(lay)
    res = CELL_M
    esdf = signed_esdf(occupancy, res)
    # Reachable space: the connected free component (capsule centre) holding the most
    # hallway cells; a room whose furniture seals a corner loses only that corner.
    free = esdf > ROBOT_RADIUS + 0.01
    labels, n = ndimage.label(free)
    hall_ids = [r.index for r in lay.rooms if r.kind == "hallway"]
    hall = np.isin(room_map, hall_ids) & free
    counts = np.bincount(labels[hall], minlength=n + 1)
    counts[0] = 0
    reachable = labels == int(np.argmax(counts))
    rooms = [
        SceneRoom(
            r.index,
            r.kind,
            CLASS_IDS[r.kind],
            r.x0 * res,
            r.y0 * res,
            r.x1 * res,
            r.y1 * res,
            r.kind in TARGET_ROOM_CLASSES,
        )
        for r in lay.rooms
    ]
    objects = [
        SceneObject(k, b.kind, CLASS_IDS[b.kind], b.room, (b.x0, b.y0, b.z0), (b.x1, b.y1, b.z1))
        for k, b in enumerate(lay.boxes)
    ]
    doors = [(d.x0 * res, d.y0 * res, d.x1 * res, d.y1 * res, d.a, d.b) for d in lay.doors]
    xy, dist, proom, edges, weights = _places(rooms, doors, esdf, reachable, room_map, origin, res)
    obj_place = np.zeros(len(objects), dtype=np.int64)
    for o in objects:
        c = np.array(o.center[:2])
        cand = np.flatnonzero(proom == o.room)
        if len(cand) == 0:
            cand = np.arange(len(xy))
        obj_place[o.index] = cand[np.argmin(np.linalg.norm(xy[cand] - c, axis=1))]
    arrays = (
        occupancy,
        esdf,
        room_map,
        reachable,
        blocks,
        block_z,
        xy,
        dist,
        proom,
        edges,
        weights,
        obj_place,
    )
    for arr in arrays:  # shared by every user of the per-process cache: read-only
        arr.flags.writeable = False
    return Scene(
        name=name,
        generator=spec.generator,
        rooms=rooms,
        objects=objects,
        doors=[d[:4] for d in doors],
        floor_area_m2=lay.floor_area_cells() * res * res,
        occupancy=occupancy,
        esdf=esdf,
        resolution=res,
        origin=origin,
        room_map=room_map,
        reachable=reachable,
        blocks=blocks,
        block_z=block_z,
        place_xy=xy,
        place_distance=dist,
        place_room=proom,
        place_edges=edges,
        place_edge_weight=weights,
        object_place=obj_place,
    )


def scene_names() -> tuple[str, ...]:
    """The named scenes (gen-<seed> scenes exist for every integer seed)."""
    return TRAIN_SCENES + TEST_SCENES
