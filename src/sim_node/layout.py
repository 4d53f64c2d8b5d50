"""Procedural office floor plans: corridor bands with rooms on both sides, joined by a spine.

A building is `n_bands` double-loaded corridors stacked north-south (room row, corridor,
room row), and, with two or more bands, one or (in long buildings) two north-south spine
corridors joining them, so that wide floors have corridor loops. Each
room row is cut into rooms whose widths and types are drawn per room, each room opening
onto its corridor through a door. The building's width is solved so that the interior
floor (rooms + corridors + door openings, walls excluded) hits the requested area.

Everything is integer cells of `CELL_M` (0.1 m), so rasterising is exact. Furniture is
placed per room type against walls and clear of door zones, so doors stay passable.

The generator is versioned (`GENERATORS`): version 1 draws every room of a row from one
mix (72% target types), version 2 (docs/task-calibration.md) draws target rooms in
suites of 3-5 rooms that open into each other (an enfilade at one depth) and keeps, as
target rooms, only the suites nearest the building's core until their free floor reaches
a drawn budget of 205-230 m^2 (an office wing); every other room is a distractor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dsgnav.labels import TARGET_ROOM_CLASSES

CELL_M = 0.1
ROBOT_PROFILE_Z = (0.475, 0.925)  # the robot's vertical profile: what the ESDF slice holds
ROBOT_RADIUS_M = 0.125  # the capsule's radius (sim_node.scene.ROBOT_RADIUS)
DRAW_MARGIN_M = 0.04  # clearance over the radius that points a reset draws keep
WALL = 2  # wall thickness, cells
CEILING_M = 2.7
DOOR = 10  # door width, cells


@dataclass
class Room:
    """An axis-aligned room, interior cells [x0, x1) x [y0, y1)."""

    index: int
    kind: str
    x0: int
    y0: int
    x1: int
    y1: int
    door_side: str = ""  # "N" or "S" for rooms in a row; "" for hallways

    @property
    def area_cells(self) -> int:
        return (self.x1 - self.x0) * (self.y1 - self.y0)


@dataclass
class Door:
    """A gap in a wall: cells [x0, x1) x [y0, y1), joining rooms `a` and `b`."""

    x0: int
    y0: int
    x1: int
    y1: int
    a: int
    b: int


@dataclass
class Box:
    """A furniture object: metres, axis-aligned, [x0, x1] x [y0, y1] x [z0, z1]."""

    kind: str
    room: int
    x0: float
    y0: float
    x1: float
    y1: float
    z0: float
    z1: float


@dataclass
class Layout:
    """Rooms, doors and furniture of one floor; `width`, `height` are interior cells."""

    width: int
    height: int
    rooms: list[Room] = field(default_factory=list)
    doors: list[Door] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    suites: list[list[int]] = field(default_factory=list)
    """room indices of each suite (rooms that open into each other), in drawing order"""

    def floor_area_cells(self) -> int:
        return sum(r.area_cells for r in self.rooms) + sum(
            (d.x1 - d.x0) * (d.y1 - d.y0) for d in self.doors
        )


# Room widths along the corridor (cells) and how often each type is drawn (version 1).
ROOM_WIDTHS = {
    "office": (30, 50),
    "open_office": (70, 120),
    "conference_room": (55, 90),
    "bathroom": (28, 40),
    "break_room": (45, 70),
    "storage_room": (25, 38),
}
ROOM_MIX = (
    ("office", 0.50),
    ("open_office", 0.08),
    ("conference_room", 0.14),
    ("bathroom", 0.09),
    ("break_room", 0.08),
    ("storage_room", 0.11),
)
MIN_ROOM = 25


@dataclass(frozen=True)
class GeneratorParams:
    """What one version of the office generator draws (docs/task-calibration.md)."""

    room_mix: tuple[tuple[str, float], ...] = ROOM_MIX
    """room types of a room row and how often each is drawn"""
    room_widths: tuple[tuple[str, tuple[int, int]], ...] = tuple(ROOM_WIDTHS.items())
    """width range along the corridor (cells) per room type"""
    row_depth: tuple[int, int] = (50, 75)
    """depth of a room row from its corridor (cells), drawn per row"""
    suite_share: float = 0.0
    """how often a room row continues with a suite instead of a single room from
    `room_mix`: 0 = no suites (version 1)"""
    suite_mix: tuple[tuple[str, float], ...] = ()
    """room types of a suite's rooms (target rooms only) and how often each is drawn"""
    suite_rooms: tuple[int, int] = (2, 4)
    """rooms per suite, inclusive; neighbours in a suite open into each other"""
    target_floor_m2: tuple[float, float] = (0.0, 0.0)
    """with suites: the free target-room floor (m^2) a building gets, drawn uniformly from
    this range; suites are kept nearest-first around the one at the building's core (an
    office wing), room by room until their free floor reaches it, the others become
    distractor rooms"""

    def widths(self, kind: str) -> tuple[int, int]:
        return dict(self.room_widths)[kind]


# Version 2: the task calibrated to the paper's difficulty (docs/task-calibration.md;
# chosen on gen-3000..3011, never on office-5..7). Frozen: results were published with it.
V2 = GeneratorParams(
    room_mix=(
        ("bathroom", 0.25),
        ("break_room", 0.35),
        ("storage_room", 0.40),
    ),
    room_widths=(
        ("office", (30, 50)),
        ("open_office", (80, 140)),
        ("conference_room", (55, 90)),
        ("bathroom", (28, 40)),
        ("break_room", (45, 80)),
        ("storage_room", (25, 45)),
    ),
    row_depth=(40, 55),
    suite_share=0.7,
    suite_mix=(("office", 0.2), ("open_office", 0.6), ("conference_room", 0.2)),
    suite_rooms=(3, 5),
    target_floor_m2=(205.0, 230.0),
)

GENERATORS: dict[int, GeneratorParams] = {1: GeneratorParams(), 2: V2}
"""Every office generator version; a version, once results were published with it, stays."""
GENERATOR_VERSION = 2
"""The version a scene name means unless a config asks for another."""


@dataclass
class _Plan:
    """The random structure that does not depend on the building width."""

    n_bands: int
    corridor: int
    depths: list[tuple[int, int]]
    spine_fracs: tuple[float, ...]

    def height(self) -> int:
        rows = sum(a + b + self.corridor + 2 * WALL for a, b in self.depths)
        return rows + WALL * (self.n_bands - 1)


def _plan(rng: np.random.Generator, area_m2: float, params: GeneratorParams) -> _Plan:
    """Draw corridor width, band count (1-3, by a plausible aspect ratio) and row depths."""
    corridor = int(rng.integers(20, 27))
    plans, weights = [], []
    for nb in (1, 2, 3):
        lo, hi = params.row_depth
        depths = [(int(rng.integers(lo, hi + 1)), int(rng.integers(lo, hi + 1))) for _ in range(nb)]
        p = _Plan(nb, corridor, depths, ())
        h = p.height() * CELL_M
        if nb > 1:
            long_floor = area_m2 / h > 45.0
            p.spine_fracs = (
                (float(rng.uniform(0.18, 0.32)), float(rng.uniform(0.68, 0.82)))
                if long_floor
                else (float(rng.uniform(0.3, 0.7)),)
            )
        aspect = area_m2 / h / h
        plans.append(p)
        ok = 0.9 <= aspect <= 4.5
        weights.append(np.exp(-1.5 * abs(np.log(aspect / 1.6))) if ok else 0.0)
    w = np.array(weights)
    if w.sum() == 0:
        w = np.array([0.0, 1.0, 0.0])
    return plans[int(rng.choice(3, p=w / w.sum()))]


def _split_row(
    rng: np.random.Generator, length: int, params: GeneratorParams
) -> list[tuple[str, int]]:
    """Cut a room row of `length` cells into (type, width) rooms with walls between them."""
    kinds = [k for k, _ in params.room_mix]
    probs = np.array([p for _, p in params.room_mix])
    out: list[tuple[str, int]] = []
    left = length
    while left > 0:
        k = kinds[int(rng.choice(len(kinds), p=probs))]
        lo, hi = params.widths(k)
        w = int(rng.integers(lo, hi + 1))
        if left - w < MIN_ROOM + WALL:
            w = left
        out.append((k, w))
        left -= w + WALL
        if left <= 0:
            break
    return out


def _split_row_suites(
    rng: np.random.Generator, length: int, params: GeneratorParams
) -> list[tuple[str, int, bool]]:
    """`_split_row` with suites: (type, width, opens into the previous room) per room."""

    def draw(mix):
        kinds = [k for k, _ in mix]
        probs = np.array([p for _, p in mix])
        return kinds[int(rng.choice(len(kinds), p=probs / probs.sum()))]

    out: list[tuple[str, int, bool]] = []
    left = length
    while left > 0:
        suite = rng.random() < params.suite_share
        n = int(rng.integers(params.suite_rooms[0], params.suite_rooms[1] + 1)) if suite else 1
        for j in range(n):
            k = draw(params.suite_mix if suite else params.room_mix)
            lo, hi = params.widths(k)
            w = int(rng.integers(lo, hi + 1))
            if left - w < MIN_ROOM + WALL:
                w = left
            out.append((k, w, suite and j > 0))
            left -= w + WALL
            if left <= 0:
                break
    return out


def _build(key: tuple[int, ...], plan: _Plan, width: int, params: GeneratorParams) -> Layout:
    """Lay out rooms and doors for an interior of `width` cells (furniture comes later)."""
    rng = np.random.default_rng([*key, 1])
    lay = Layout(width=width, height=plan.height())
    rooms = lay.rooms

    def add(kind: str, x0: int, y0: int, x1: int, y1: int, side: str = "") -> Room:
        r = Room(len(rooms), kind, x0, y0, x1, y1, side)
        rooms.append(r)
        return r

    suites: list[list[Room]] = []
    spines = [
        (sx, sx + plan.corridor) for sx in (int(f * width) // 2 * 2 for f in plan.spine_fracs)
    ]
    y = 0
    corridors: list[tuple[int, int]] = []
    row_specs: list[tuple[int, int, str]] = []  # (y0, y1, door side)
    for da, db in plan.depths:
        row_specs.append((y, y + da, "N"))
        cy0 = y + da + WALL
        corridors.append((cy0, cy0 + plan.corridor))
        row_specs.append((cy0 + plan.corridor + WALL, cy0 + plan.corridor + WALL + db, "S"))
        y = cy0 + plan.corridor + WALL + db + WALL
    # Hallways: corridor pieces (split around the spines and into <= 16 m pieces), spines.
    cuts_x = [0] + [v for s in spines for v in s] + [width]
    corridor_rooms: list[list[Room]] = []
    for cy0, cy1 in corridors:
        pieces = list(zip(cuts_x[0::2], cuts_x[1::2], strict=True))
        mine = []
        for a, b in pieces:
            n = max(1, int(np.ceil((b - a) / 160)))
            cuts = np.linspace(a, b, n + 1).astype(int)
            for c0, c1 in zip(cuts[:-1], cuts[1:], strict=True):
                if c1 - c0 > 0:
                    mine.append(add("hallway", int(c0), cy0, int(c1), cy1))
        corridor_rooms.append(mine)
    for s0, s1 in spines:  # a spine owns its junction squares with every corridor
        add("hallway", s0, corridors[0][0], s1, corridors[-1][1])
    # Room rows, each facing the corridor of its band.
    for ri, (y0, y1, side) in enumerate(row_specs):
        band = ri // 2
        cut = bool(spines) and not (ri == 0 or ri == len(row_specs) - 1)
        segs = [(0, width)]
        if cut:
            segs = [
                (a + (WALL if a else 0), b - (WALL if b != width else 0))
                for a, b in zip(cuts_x[0::2], cuts_x[1::2], strict=True)
            ]
        for a, b in segs:
            x = a
            if params.suite_share > 0:
                row = _split_row_suites(rng, b - a, params)
            else:
                row = [(k, w, False) for k, w in _split_row(rng, b - a, params)]
            for kind, w, joined in row:
                if params.suite_share > 0 and not joined:
                    dy = int(rng.integers(y0 + 10, max(y0 + 10, y1 - 10 - DOOR) + 1))
                r = add(kind, x, y0, x + w, y1, side)
                if kind in dict(params.suite_mix):
                    if not joined:
                        suites.append([])
                    suites[-1].append(r)
                x += w + WALL
                if joined:  # a suite's inner doors line up at one depth (an enfilade)
                    lay.doors.append(Door(r.x0 - WALL, dy, r.x0, dy + DOOR, r.index - 1, r.index))
                n_doors = 2 if w >= 70 else 1
                for k in range(n_doors):
                    lo = r.x0 + 4 + k * (w // n_doors)
                    hi = r.x0 + (k + 1) * (w // n_doors) - 4 - DOOR
                    dx = int(rng.integers(lo, max(lo, hi) + 1))
                    dy0, dy1 = (y1, y1 + WALL) if side == "N" else (y0 - WALL, y0)
                    cx = dx + DOOR // 2
                    hall = _hall_at(corridor_rooms[band], spines, cx, rooms)
                    lay.doors.append(Door(dx, dy0, dx + DOOR, dy1, r.index, hall))
    lay.suites = [[r.index for r in suite] for suite in suites]
    # Normalise types: open offices are offices; ensure every type appears at least once.
    for r in rooms:
        if r.kind == "open_office":
            r.kind = "office"
    need = ["conference_room", "bathroom", "break_room", "storage_room", "conference_room"]
    offices = [r for r in rooms if r.kind == "office"]
    for kind in need:
        have = sum(r.kind == kind for r in rooms)
        if have < (2 if kind == "conference_room" else 1) and len(offices) > 4:
            lo, hi = params.widths(kind)
            mid = 0.5 * (lo + hi)  # the office closest in width to this type (ties: random)
            gap = np.array([abs(r.x1 - r.x0 - mid) + rng.random() for r in offices])
            pick = offices[int(np.argmin(gap))]
            pick.kind = kind
            offices.remove(pick)
    return lay


def _free_floor_m2(lay: Layout, room: Room, margin_m: float) -> float:
    """Floor of `room` farther than `margin_m` from its walls and from furniture at the
    robot's height: what `sim_node.scene` will call free target floor, estimated here."""
    from scipy import ndimage

    occ = np.ones((room.y1 - room.y0 + 2, room.x1 - room.x0 + 2), dtype=bool)
    occ[1:-1, 1:-1] = False
    for b in lay.boxes:
        if b.room != room.index or not (b.z0 < ROBOT_PROFILE_Z[1] and b.z1 > ROBOT_PROFILE_Z[0]):
            continue
        c0, c1 = int(round(b.x0 / CELL_M)) - room.x0 + 1, int(round(b.x1 / CELL_M)) - room.x0 + 1
        r0, r1 = int(round(b.y0 / CELL_M)) - room.y0 + 1, int(round(b.y1 / CELL_M)) - room.y0 + 1
        occ[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = True
    free = ndimage.distance_transform_edt(~occ) * CELL_M - 0.5 * CELL_M > margin_m
    return float(free.sum()) * CELL_M**2


def _office_wing(lay: Layout, rng: np.random.Generator, params: GeneratorParams) -> None:
    """Keep the suites nearest to the suite at the building's core, room by room, until
    their free floor reaches a drawn budget; the other rooms become
    distractor rooms (their inner doors stay) and are furnished again for their new type."""
    if not lay.suites:
        return
    rooms = lay.rooms
    budget = float(rng.uniform(*params.target_floor_m2))
    centre = np.array(
        [
            np.mean([[rooms[i].x0 + rooms[i].x1, rooms[i].y0 + rooms[i].y1] for i in suite], 0)
            for suite in lay.suites
        ]
    )
    mid = np.array([lay.width, lay.height], dtype=np.float64)  # both doubled: same scale
    core = int(np.argmin(np.linalg.norm(centre - mid, axis=1)))
    order = np.argsort(np.linalg.norm(centre - centre[core], axis=1), kind="stable")
    kinds = [k for k, _ in params.room_mix]
    probs = np.array([p for _, p in params.room_mix])
    used, dropped = 0.0, []
    for k in order:
        for i in lay.suites[k]:  # room by room, so the last suite may end early
            if rooms[i].kind not in TARGET_ROOM_CLASSES:
                continue  # made a distractor type by the every-type rule of `_build`
            area = _free_floor_m2(lay, rooms[i], ROBOT_RADIUS_M + DRAW_MARGIN_M)
            if used < budget:
                used += area
            else:
                dropped.append(i)
    for i in dropped:
        rooms[i].kind = kinds[int(rng.choice(len(kinds), p=probs / probs.sum()))]
    gone = set(dropped)
    lay.boxes = [b for b in lay.boxes if b.room not in gone]
    zones = _door_zones(lay)
    for i in sorted(gone):
        FURNISH[rooms[i].kind](_Placer(lay, rooms[i], zones), rng)


def _hall_at(halls: list[Room], spines: list[tuple[int, int]], cx: int, rooms: list[Room]) -> int:
    for h in halls:
        if h.x0 <= cx < h.x1:
            return h.index
    # a door in front of the spine junction opens onto the spine
    return next(
        r.index
        for r in rooms
        if r.kind == "hallway" and r.x0 <= cx < r.x1 and any(r.x0 == s0 for s0, _ in spines)
    )


def generate_layout(
    key: int | tuple[int, ...], area_m2: float, params: GeneratorParams | None = None
) -> Layout:
    """The floor plan of seed `key` whose interior floor area is close to `area_m2`.

    `key` is the entropy of every random draw (an int or a tuple of ints, see
    `sim_node.scene.SceneSpec.key`); `params` the generator version's (default: version 1).
    """
    key = (key,) if isinstance(key, int) else tuple(key)
    params = params or GENERATORS[1]
    plan = _plan(np.random.default_rng([*key, 0]), area_m2, params)
    target = area_m2 / CELL_M**2
    w = int(target / plan.height())
    lay = _build(key, plan, w, params)
    for _ in range(4):
        a = lay.floor_area_cells()
        if abs(a - target) / target < 0.01:
            break
        w = max(200, int(round(w * target / a)))
        lay = _build(key, plan, w, params)
    place_furniture(lay, np.random.default_rng([*key, 2]))
    if params.suite_share > 0:
        _office_wing(lay, np.random.default_rng([*key, 3]), params)
    return lay


# ---- furniture ---------------------------------------------------------------------------

# class: (size along the wall, depth from the wall, height), metres
SIZES = {
    "desk": (1.4, 0.7, 0.75),
    "chair": (0.5, 0.5, 0.9),
    "cabinet": (0.5, 0.6, 1.2),
    "shelf": (1.0, 0.4, 1.8),
    "plant": (0.4, 0.4, 1.1),
    "trash_can": (0.3, 0.3, 0.6),
    "whiteboard": (1.6, 0.1, 2.0),
    "printer": (0.6, 0.5, 1.0),
    "toilet": (0.45, 0.7, 0.8),
    "sink": (0.6, 0.5, 0.9),
    "counter": (1.6, 0.6, 0.9),
    "refrigerator": (0.8, 0.7, 1.8),
    "sofa": (1.8, 0.8, 0.85),
    "coffee_table": (1.0, 0.5, 0.45),
    "table": (1.2, 0.8, 0.75),
    "box": (0.5, 0.5, 0.5),
    "conference_table": (3.0, 1.2, 0.75),
}


class _Placer:
    """Places boxes in one room's frame: u along the door wall, v from the door wall inward."""

    def __init__(self, lay: Layout, room: Room, zones: list[tuple[float, float, float, float]]):
        self.lay, self.room, self.zones = lay, room, zones
        self.x0, self.y0 = room.x0 * CELL_M, room.y0 * CELL_M
        self.x1, self.y1 = room.x1 * CELL_M, room.y1 * CELL_M
        self.w = self.x1 - self.x0
        self.d = self.y1 - self.y0
        self.mine: list[Box] = []

    def to_xy(self, u0: float, v0: float, u1: float, v1: float) -> tuple[float, ...]:
        if self.room.door_side == "N":
            return (self.x0 + u0, self.y1 - v1, self.x0 + u1, self.y1 - v0)
        return (self.x0 + u0, self.y0 + v0, self.x0 + u1, self.y0 + v1)

    def put(
        self,
        kind: str,
        u0: float,
        v0: float,
        du: float,
        dv: float,
        z0: float = 0.0,
        z1: float | None = None,
    ) -> bool:
        """Place a box at local (u0, v0) of size (du, dv); False when it does not fit."""
        x0, y0, x1, y1 = self.to_xy(u0, v0, u0 + du, v0 + dv)
        x0, y0, x1, y1 = (round(v, 2) for v in (x0, y0, x1, y1))
        if x0 < self.x0 - 1e-6 or y0 < self.y0 - 1e-6 or x1 > self.x1 + 1e-6 or y1 > self.y1 + 1e-6:
            return False
        for zx0, zy0, zx1, zy1 in self.zones:
            if x0 < zx1 and zx0 < x1 and y0 < zy1 and zy0 < y1:
                return False
        for b in self.mine:
            if x0 < b.x1 + 0.05 and b.x0 - 0.05 < x1 and y0 < b.y1 + 0.05 and b.y0 - 0.05 < y1:
                return False
        h = SIZES[kind][2]
        box = Box(kind, self.room.index, x0, y0, x1, y1, z0, z1 if z1 is not None else h)
        self.mine.append(box)
        self.lay.boxes.append(box)
        return True

    def along_wall(self, kind: str, u: float, back: bool) -> bool:
        """A box against the back wall (back=True) or the door wall, centred at u."""
        su, sv, _ = SIZES[kind]
        v0 = self.d - sv if back else 0.0
        return self.put(kind, u - su / 2, v0, su, sv)

    def side_wall(self, kind: str, v: float, left: bool) -> bool:
        """A box against a side wall, centred at depth v (rotated to face the room)."""
        su, sv, _ = SIZES[kind]
        u0 = 0.0 if left else self.w - sv
        return self.put(kind, u0, v - su / 2, sv, su)


def _door_zones(lay: Layout) -> list[tuple[float, float, float, float]]:
    """Keep-out boxes on both sides of every door, 1.3 m deep, 0.3 m wider than the door."""
    zones = []
    for d in lay.doors:
        x0, y0, x1, y1 = d.x0 * CELL_M, d.y0 * CELL_M, d.x1 * CELL_M, d.y1 * CELL_M
        if d.y1 - d.y0 == WALL:  # door in a horizontal wall
            zones.append((x0 - 0.3, y0 - 1.3, x1 + 0.3, y1 + 1.3))
        else:
            zones.append((x0 - 1.3, y0 - 0.3, x1 + 1.3, y1 + 0.3))
    return zones


def place_furniture(lay: Layout, rng: np.random.Generator) -> None:
    """Furnish every room by its type; objects hug walls and leave doors and aisles free."""
    zones = _door_zones(lay)
    for room in lay.rooms:
        p = _Placer(lay, room, zones)
        FURNISH[room.kind](p, rng)


def _office(p: _Placer, rng: np.random.Generator) -> None:
    if p.w >= 6.5:  # open-plan office: desk islands on a lattice
        for u in np.arange(0.9, p.w - 1.5, 2.4):
            for v in np.arange(2.2, p.d - 0.8, 2.1):
                if p.put("desk", u, v, 1.4, 0.7):
                    p.put("chair", u + 0.45, v - 0.6, 0.5, 0.5)
        p.side_wall("cabinet", 1.8, left=True)
        p.side_wall("printer", 1.8, left=False)
        p.along_wall("plant", p.w - 0.4, back=True)
        return
    u = float(rng.uniform(1.0, max(1.0, p.w - 1.0)))
    p.along_wall("desk", u, back=True)
    p.put("chair", u - 0.25, p.d - 1.3, 0.5, 0.5)
    left = bool(rng.integers(2))
    p.side_wall("cabinet", p.d - 0.4, left=not left)
    p.side_wall("shelf", p.d / 2, left=left)
    if rng.random() < 0.6:
        p.put("plant", p.w - 0.45, p.d - 0.45, 0.4, 0.4)
    p.put("trash_can", 0.05, p.d - 0.35, 0.3, 0.3)
    if p.d > 6.0 and rng.random() < 0.5:  # a second desk by the window
        p.put("desk", 0.05, p.d / 2 - 0.7, 0.7, 1.4)
        p.put("chair", 0.8, p.d / 2 - 0.25, 0.5, 0.5)


def _conference(p: _Placer, rng: np.random.Generator) -> None:
    lu = max(1.6, p.w - 2.8)
    lv = min(1.4, max(0.9, p.d - 3.6))
    lv_depth = max(1.6, p.d - 3.0)
    if lv_depth > lu:  # table along the depth of the room
        lu, lv = lv, lv_depth
    u0 = (p.w - lu) / 2
    v0 = 1.4 + (p.d - 1.4 - lv) / 2
    p.put("conference_table", u0, v0, lu, lv)
    if lu >= lv:
        for u in np.arange(u0 + 0.2, u0 + lu - 0.5, 0.8):
            p.put("chair", u, v0 - 0.6, 0.5, 0.5)
            p.put("chair", u, v0 + lv + 0.1, 0.5, 0.5)
    else:
        for v in np.arange(v0 + 0.2, v0 + lv - 0.5, 0.8):
            p.put("chair", u0 - 0.6, v, 0.5, 0.5)
            p.put("chair", u0 + lu + 0.1, v, 0.5, 0.5)
    p.along_wall("whiteboard", p.w / 2, back=True)
    p.put("plant", 0.05, p.d - 0.45, 0.4, 0.4)
    p.put("cabinet", p.w - 0.65, p.d - 0.65, 0.6, 0.6)


def _bathroom(p: _Placer, rng: np.random.Generator) -> None:
    left = bool(rng.integers(2))
    for v in np.arange(2.2, p.d - 0.5, 1.0):
        p.side_wall("toilet", v, left=left)
    for v in (1.6, 2.4):
        p.side_wall("sink", v, left=not left)
    p.side_wall("trash_can", 3.0, left=not left)


def _break_room(p: _Placer, rng: np.random.Generator) -> None:
    u = 0.05
    p.put("refrigerator", u, p.d - 0.75, 0.8, 0.7)
    u += 0.9
    while u + 1.6 <= p.w - 0.05:
        p.along_wall("counter", u + 0.8, back=True)
        u += 1.65
        if u + 0.6 <= p.w - 0.05 and not any(b.kind == "sink" for b in p.mine):
            p.along_wall("sink", u + 0.3, back=True)
            u += 0.65
    tu, tv = p.w / 2 - 0.6, p.d / 2 - 0.1
    if p.put("table", tu, tv, 1.2, 0.8):
        p.put("chair", tu + 0.1, tv - 0.6, 0.5, 0.5)
        p.put("chair", tu + 0.6, tv + 0.9, 0.5, 0.5)
    if p.w >= 5.0 and rng.random() < 0.7:
        p.side_wall("sofa", p.d / 2, left=True)
        p.put("coffee_table", 1.0, p.d / 2 - 0.5, 0.5, 1.0)
    p.put("trash_can", p.w - 0.35, 1.4, 0.3, 0.3)


def _storage(p: _Placer, rng: np.random.Generator) -> None:
    for v in np.arange(1.8, p.d - 0.4, 1.1):
        p.side_wall("shelf", v, left=True)
        if rng.random() < 0.7:
            p.side_wall("shelf", v, left=False)
    for _ in range(int(rng.integers(2, 5))):
        p.put(
            "box",
            float(rng.uniform(0.9, max(0.9, p.w - 1.4))),
            float(rng.uniform(p.d - 1.5, p.d - 0.55)),
            0.5,
            0.5,
        )
    p.put("cabinet", p.w / 2 - 0.25, p.d - 0.6, 0.5, 0.6)


def _hallway(p: _Placer, rng: np.random.Generator) -> None:
    long_x = p.w >= p.d
    n = int((p.w if long_x else p.d) / 6.0)
    for i in range(n):
        kind = ("plant", "trash_can", "printer", "plant")[int(rng.integers(4))]
        su, sv, _ = SIZES[kind]
        s = float(rng.uniform(i * 6.0 + 0.5, i * 6.0 + 5.0))
        side = bool(rng.integers(2))
        if long_x:
            p.put(kind, s, 0.0 if side else p.d - sv, su, sv)
        else:
            p.put(kind, 0.0 if side else p.w - sv, s, sv, su)


FURNISH = {
    "office": _office,
    "conference_room": _conference,
    "bathroom": _bathroom,
    "break_room": _break_room,
    "storage_room": _storage,
    "hallway": _hallway,
}
