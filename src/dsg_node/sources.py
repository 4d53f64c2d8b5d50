"""DSG sources behind one interface: what part of a scene graph the robot has observed.

- `RevealSource`: the paper's simulated online DSG (Sec. 4): a ground-truth graph revealed
  step by step. Each step the places inside the reveal field of view (default 90 deg, as
  the authors' code; the cameras stay 60 deg) that are not occluded are added: the
  Bresenham line from the robot's cell to the place's cell must have ESDF > the occlusion
  threshold (0.05 m) in every cell; an optional max range. Then the objects linked to
  them (the authors' code never admitted objects; we do) and their rooms (at once, or, with
  `delayed_rooms`, once that fraction of the room's places was seen). Edges are those of
  the source graph among observed nodes (the observation builder selects them). With
  `reveal_neighbours` (the authors' code) a visible place's neighbour places are observed
  too, as nodes: revealed but not seen (the frontier feature tells the two apart).
- `ObservedSource`: a graph taken as observed in full: a spark_dsg file, or the latest
  live snapshot (Hydra's `DsgUpdate`), swapped in with `replace`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol

import numpy as np
from numba import njit

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace, cell_of, line_free
from dsg_node.labels import LabelMap
from dsgnav.layers import OBJECTS, PLACES, ROOMS


class DsgSource(Protocol):
    """Yields, per robot pose, which nodes of `graph` are in the observed DSG."""

    graph: SceneGraph
    version: int  # bumped whenever `graph` is replaced (a new live snapshot)

    def reset(self) -> None:
        """Forget everything observed (new episode)."""
        ...

    def update(self, x: float, y: float, yaw: float) -> np.ndarray:
        """bool[N] over `graph` rows: the nodes observed (accumulated unless no_memory)."""
        ...

    def seen_places(self) -> np.ndarray:
        """bool[N] over `graph` rows: the places the sensor has seen (the frontier feature)."""
        ...


@njit(cache=True)
def reveal_step(
    esdf,
    res,
    ox,
    oy,
    rx,
    ry,
    yaw,
    cos_half_fov,
    max_range,
    threshold,
    check_occlusion,
    memory,
    neighbours,
    place_rows,
    place_xy,
    place_cells,
    p2o_ptr,
    p2o_rows,
    nb_ptr,
    nb_places,
    place_room,
    room_need,
    room_seen,
    place_seen,
    visible,
    observed,
):
    """One reveal step; updates `place_seen`, `room_seen`, `visible`, `observed` in place.

    A place p is visible when (1) it is at the robot or its bearing is within the half
    field of view of the heading, (2) max_range <= 0 or it lies within max_range, and (3)
    `check_occlusion` is off or the Bresenham line robot -> p is free (> threshold).
    With memory, places already seen are not tested again (the observed set only grows).
    With `neighbours`, a visible place's neighbour places (`nb_ptr`/`nb_places`, CSR in
    place index space) are observed too, as nodes only: not seen, and without their
    objects and rooms.
    """
    r0, c0 = cell_of(rx, ry, res, ox, oy)
    hx, hy = math.cos(yaw), math.sin(yaw)
    if not memory:
        observed[:] = False
    n_new = 0
    for p in range(place_rows.shape[0]):
        visible[p] = False
        if memory and place_seen[p]:
            continue
        dx = place_xy[p, 0] - rx
        dy = place_xy[p, 1] - ry
        d = math.sqrt(dx * dx + dy * dy)
        if max_range > 0.0 and d > max_range:
            continue
        if d > 0.0 and dx * hx + dy * hy < cos_half_fov * d:
            continue
        if check_occlusion and not line_free(
            esdf, r0, c0, place_cells[p, 0], place_cells[p, 1], threshold
        ):
            continue
        visible[p] = True
        n_new += 1
        first = not place_seen[p]
        place_seen[p] = True
        observed[place_rows[p]] = True
        for q in range(p2o_ptr[p], p2o_ptr[p + 1]):
            observed[p2o_rows[q]] = True
        if neighbours:
            for q in range(nb_ptr[p], nb_ptr[p + 1]):
                observed[place_rows[nb_places[q]]] = True
        room = place_room[p]
        if room >= 0:
            if first:
                room_seen[room] += 1
            if room_seen[room] >= room_need[room]:
                observed[room] = True
    return n_new


class RevealSource:
    """The simulated online DSG: reveal a ground-truth `graph` as the robot looks around."""

    def __init__(
        self,
        graph: SceneGraph,
        free_space: EsdfFreeSpace,
        fov_deg: float = 90.0,
        occlusion_threshold: float = 0.05,
        max_range: float = 0.0,
        check_occlusion: bool = True,
        memory: bool = True,
        delayed_rooms: float = 0.0,
        reveal_neighbours: bool = False,
    ):
        self.graph = graph
        self.version = 0
        self.free_space = free_space
        self.cos_half_fov = math.cos(math.radians(fov_deg) / 2.0)
        self.occlusion_threshold = float(occlusion_threshold)
        self.max_range = float(max_range)
        self.check_occlusion = bool(check_occlusion)
        self.memory = bool(memory)
        self.reveal_neighbours = bool(reveal_neighbours)
        n = graph.num_nodes
        self.place_rows = np.flatnonzero(graph.layer == PLACES).astype(np.int64)
        self.place_xy = np.ascontiguousarray(graph.position[self.place_rows, :2])
        res, (ox, oy) = free_space.resolution, free_space.origin
        self.place_cells = np.stack(
            [
                np.floor((self.place_xy[:, 1] - oy) / res),
                np.floor((self.place_xy[:, 0] - ox) / res),
            ],
            axis=1,
        ).astype(np.int64)
        place_pos = np.full(n, -1, dtype=np.int64)
        place_pos[self.place_rows] = np.arange(self.place_rows.size)
        # place -> objects (CSR) and place -> room (a place in no room has -1)
        po, ob = graph.linked(PLACES, OBJECTS)
        order = np.argsort(place_pos[po], kind="stable")
        self.p2o_rows = ob[order].astype(np.int64)
        self.p2o_ptr = np.zeros(self.place_rows.size + 1, dtype=np.int64)
        np.cumsum(np.bincount(place_pos[po], minlength=self.place_rows.size), out=self.p2o_ptr[1:])
        # place -> neighbour places (CSR in place index space), for `reveal_neighbours`
        e = graph.edges
        pp = (graph.layer[e[:, 0]] == PLACES) & (graph.layer[e[:, 1]] == PLACES)
        a = place_pos[np.concatenate([e[pp, 0], e[pp, 1]])]
        b = place_pos[np.concatenate([e[pp, 1], e[pp, 0]])]
        self.nb_places = b[np.argsort(a, kind="stable")].astype(np.int64)
        self.nb_ptr = np.zeros(self.place_rows.size + 1, dtype=np.int64)
        np.cumsum(np.bincount(a, minlength=self.place_rows.size), out=self.nb_ptr[1:])
        pr, ro = graph.linked(PLACES, ROOMS)
        self.place_room = np.full(self.place_rows.size, -1, dtype=np.int64)
        self.place_room[place_pos[pr]] = ro  # a place linked to two rooms keeps the last
        children = np.bincount(self.place_room[self.place_room >= 0], minlength=n)
        self.room_need = np.maximum(np.ceil(delayed_rooms * children - 1e-9), 1).astype(np.int64)
        self.reset()

    def reset(self) -> None:
        n = self.graph.num_nodes
        self.room_seen = np.zeros(n, dtype=np.int64)
        self.place_seen = np.zeros(self.place_rows.size, dtype=np.bool_)
        self.visible = np.zeros(self.place_rows.size, dtype=np.bool_)
        self.observed = np.zeros(n, dtype=np.bool_)

    def update(self, x: float, y: float, yaw: float) -> np.ndarray:
        fs = self.free_space
        reveal_step(
            fs.esdf,
            fs.resolution,
            fs.origin[0],
            fs.origin[1],
            float(x),
            float(y),
            float(yaw),
            self.cos_half_fov,
            self.max_range,
            self.occlusion_threshold,
            self.check_occlusion,
            self.memory,
            self.reveal_neighbours,
            self.place_rows,
            self.place_xy,
            self.place_cells,
            self.p2o_ptr,
            self.p2o_rows,
            self.nb_ptr,
            self.nb_places,
            self.place_room,
            self.room_need,
            self.room_seen,
            self.place_seen,
            self.visible,
            self.observed,
        )
        return self.observed

    def seen_places(self) -> np.ndarray:
        """bool[N]: the places the sensor has seen (with memory: ever; without: this step),
        not those observed only as a revealed neighbour."""
        seen = np.zeros(self.graph.num_nodes, dtype=np.bool_)
        seen[self.place_rows[self.place_seen if self.memory else self.visible]] = True
        return seen


class ObservedSource:
    """A scene graph taken as observed in full: a spark_dsg file or live Hydra snapshots."""

    def __init__(self, graph: SceneGraph):
        self.graph = graph
        self.version = 0
        self.observed = np.ones(graph.num_nodes, dtype=np.bool_)

    @classmethod
    def from_file(cls, path: str | Path, label_map: LabelMap | None = None) -> ObservedSource:
        """A spark_dsg file, read and checked by `dsg_node.check.load_graph_file` (one
        GraphFileError line for a broken file, as the node gives)."""
        from dsg_node.check import load_graph_file

        return cls(load_graph_file(path, label_map))

    @classmethod
    def from_binary(cls, payload: bytes, label_map: LabelMap | None = None) -> ObservedSource:
        return cls(SceneGraph.from_binary(payload, label_map))

    def replace(self, graph: SceneGraph) -> None:
        """Take a new full snapshot (Hydra publishes the whole graph each update)."""
        self.graph = graph
        self.version += 1
        self.observed = np.ones(graph.num_nodes, dtype=np.bool_)

    def reset(self) -> None:
        pass

    def update(self, x: float, y: float, yaw: float) -> np.ndarray:
        return self.observed

    def seen_places(self) -> np.ndarray:
        """bool[N]: a graph taken as observed counts as seen in full."""
        return self.observed & (self.graph.layer == PLACES)
