"""A small synthetic office for the dsg_node tests: ESDF grid + ground-truth DSG.

3 x 2 rooms of 8 m x 8 m behind walls with 1 m doors, furniture boxes as obstacles and
objects, places on a 1 m lattice in free space, rooms, one building. Built independently
of sim_node so that dsg_node can be tested before (and without) the simulator.
"""

from __future__ import annotations

import numpy as np
import spark_dsg as sd

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace
from dsgnav.labels import CLASS_IDS, OBJECT_CLASSES, ROOM_CLASSES

RES = 0.05
ROOM_M = 8.0


def synthetic_office(seed: int = 0, cols: int = 3, rows: int = 2):
    """(SceneGraph, EsdfFreeSpace) of a random little office."""
    rng = np.random.default_rng(seed)
    w_m, h_m = cols * ROOM_M, rows * ROOM_M
    origin = (-1.0, -2.0)  # not at zero, to catch frame mistakes
    h, w = int(round(h_m / RES)), int(round(w_m / RES))
    occ = np.zeros((h, w), dtype=np.int8)
    wall = 3  # cells (0.15 m)
    occ[:wall, :] = occ[-wall:, :] = occ[:, :wall] = occ[:, -wall:] = 100
    cell = int(round(ROOM_M / RES))
    door = int(round(1.0 / RES))
    for c in range(1, cols):
        x0 = c * cell
        occ[:, x0 - 1 : x0 + 2] = 100
        for r in range(rows):
            mid = r * cell + cell // 2 + int(rng.integers(-40, 40))
            occ[mid - door // 2 : mid + door // 2, x0 - 1 : x0 + 2] = 0
    for r in range(1, rows):
        y0 = r * cell
        occ[y0 - 1 : y0 + 2, :] = 100
        for c in range(cols):
            mid = c * cell + cell // 2 + int(rng.integers(-40, 40))
            occ[y0 - 1 : y0 + 2, mid - door // 2 : mid + door // 2] = 0
    boxes = []
    for r in range(rows):
        for c in range(cols):
            for _ in range(int(rng.integers(2, 5))):
                bw, bh = rng.uniform(0.4, 1.6, size=2)
                cx = c * ROOM_M + rng.uniform(1.5, ROOM_M - 1.5)
                cy = r * ROOM_M + rng.uniform(1.5, ROOM_M - 1.5)
                r0, r1 = int((cy - bh / 2) / RES), int((cy + bh / 2) / RES)
                c0, c1 = int((cx - bw / 2) / RES), int((cx + bw / 2) / RES)
                occ[r0:r1, c0:c1] = 100
                boxes.append((r * cols + c, cx + origin[0], cy + origin[1], bw, bh))
    fs = EsdfFreeSpace.from_occupancy(occ, RES, origin)

    ids, layer, pos, bbox, sem, clear, edges = [], [], [], [], [], [], []

    def add(symbol, lid, p, box=(np.nan,) * 3, cls=-1, d=np.nan):
        ids.append(sd.NodeSymbol(symbol[0], symbol[1]).value)
        layer.append(lid)
        pos.append(p)
        bbox.append(box)
        sem.append(cls)
        clear.append(d)
        return len(ids) - 1

    building = add(("B", 0), 5, (w_m / 2 + origin[0], h_m / 2 + origin[1], 5.0))
    room_rows = []
    for r in range(rows):
        for c in range(cols):
            name = ROOM_CLASSES[int(rng.integers(len(ROOM_CLASSES)))]
            p = ((c + 0.5) * ROOM_M + origin[0], (r + 0.5) * ROOM_M + origin[1], 1.5)
            room_rows.append(add(("R", r * cols + c), 4, p, cls=CLASS_IDS[name]))
            edges.append((building, room_rows[-1]))
    for r in range(rows):
        for c in range(cols):
            if c + 1 < cols:
                edges.append((room_rows[r * cols + c], room_rows[r * cols + c + 1]))
            if r + 1 < rows:
                edges.append((room_rows[r * cols + c], room_rows[(r + 1) * cols + c]))
    lattice = {}
    k = 0
    for iy in range(int(h_m)):
        for ix in range(int(w_m)):
            x, y = origin[0] + ix + 0.5, origin[1] + iy + 0.5
            d = float(fs.distance(np.array([[x, y]]))[0])
            if d < 0.3:
                continue
            row = add(("p", k), 3, (x, y, 0.0), d=d)
            k += 1
            lattice[(ix, iy)] = row
            room = int(iy // ROOM_M) * cols + int(ix // ROOM_M)
            if rng.random() > 0.05:  # a few places in no room, as real graphs have
                edges.append((room_rows[room], row))
    for (ix, iy), row in lattice.items():
        for nb in ((ix + 1, iy), (ix, iy + 1)):
            other = lattice.get(nb)
            if (
                other is not None
                and fs.segment_free(np.array(pos[row][:2]), np.array(pos[other][:2]), 0.05)[0]
            ):
                edges.append((row, other))
    place_rows = np.array(list(lattice.values()))
    place_xy = np.array([pos[i][:2] for i in place_rows])
    for i, (_room, cx, cy, bw, bh) in enumerate(boxes):
        name = OBJECT_CLASSES[int(rng.integers(len(OBJECT_CLASSES)))]
        o = add(("O", i), 2, (cx, cy, 0.4), box=(bw, bh, 0.8), cls=CLASS_IDS[name])
        near = place_rows[np.argmin(np.hypot(*(place_xy - (cx, cy)).T))]
        edges.append((o, int(near)))
    e = np.array([(min(a, b), max(a, b)) for a, b in edges], dtype=np.int64)
    e = np.unique(e, axis=0)
    graph = SceneGraph(
        ids=np.array(ids, dtype=np.uint64),
        layer=np.array(layer, dtype=np.uint8),
        position=np.array(pos, dtype=np.float64),
        bbox=np.array(bbox, dtype=np.float32),
        semantic=np.array(sem, dtype=np.int16),
        clearance=np.array(clear, dtype=np.float32),
        edges=e,
    )
    return graph, fs


_CACHE: dict[int, tuple] = {}


def office(seed: int = 0):
    """Cached `synthetic_office(seed)` (building it takes about a second)."""
    if seed not in _CACHE:
        _CACHE[seed] = synthetic_office(seed)
    return _CACHE[seed]
