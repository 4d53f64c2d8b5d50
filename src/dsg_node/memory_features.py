"""The observation's optional exploration-memory features and room links (issue 27).

Each is off by default (the paper's observation) and switched on by its
`ObservationConfig` field; `dsg_node.observation` writes the columns. Everything here is
computed on the full observed graph (before pruning), so pruning stays exact:

- frontier (`frontier_feature`): a place with a neighbour place in the source graph that
  the sensor has not seen (unrevealed, or revealed only as a neighbour by
  `reveal_neighbours`): where the explored part of the graph ends.
- room memory (`room_memory`): a room is entered once the place nearest the robot (x-y,
  over all places of the source graph, as the traversal flag reads every node) belongs
  to it; its visited fraction is the share of its observed places whose traversal flag
  is set. SceneGraph keeps no room extents (only objects have a bounding box), hence the
  nearest-place rule rather than a room box.
- room links (`room_links`): room-room edges between rooms whose places are joined by a
  place-place edge of the source graph (a door), so an action node reaches the rooms
  beyond the current one in a few hops. They are added to the source graph's adjacency,
  so an edge is in an observation exactly when both rooms are observed.
"""

from __future__ import annotations

import numpy as np

from dsg_node.dsg import SceneGraph
from dsgnav.layers import PLACES, ROOMS


def place_pairs(graph: SceneGraph) -> tuple[np.ndarray, np.ndarray]:
    """Place-place edges of `graph` in both directions, (from row, to row); cached."""
    if "place_pairs" not in graph.cache:
        e = graph.edges
        pp = (graph.layer[e[:, 0]] == PLACES) & (graph.layer[e[:, 1]] == PLACES)
        a, b = e[pp, 0], e[pp, 1]
        graph.cache["place_pairs"] = (np.concatenate([a, b]), np.concatenate([b, a]))
    return graph.cache["place_pairs"]


def frontier_places(graph: SceneGraph, seen: np.ndarray) -> np.ndarray:
    """bool[N]: the places with at least one neighbour place not in `seen` (bool[N])."""
    src, dst = place_pairs(graph)
    out = np.zeros(graph.num_nodes, dtype=np.bool_)
    out[src[~seen[dst]]] = True
    return out


def door_links(graph: SceneGraph) -> np.ndarray:
    """int64[K, 2] room rows (i < j) joined by a place-place edge between their places,
    without the room-room edges the graph already has; cached."""
    if "door_links" in graph.cache:
        return graph.cache["door_links"]
    pr, ro = graph.linked(PLACES, ROOMS)
    src, dst = place_pairs(graph)
    # every (room of src, room of dst) over the place edges, a place in several rooms in each
    order = np.argsort(pr, kind="stable")
    pr, ro = pr[order], ro[order]
    start = np.searchsorted(pr, np.arange(graph.num_nodes))
    stop = np.searchsorted(pr, np.arange(graph.num_nodes), side="right")
    pairs = set()
    for i, j in zip(src.tolist(), dst.tolist(), strict=True):
        for a in ro[start[i] : stop[i]].tolist():
            for b in ro[start[j] : stop[j]].tolist():
                if a < b:
                    pairs.add((a, b))
    e = graph.edges
    pairs -= {(int(i), int(j)) for i, j in e[graph.layer[e[:, 0]] == graph.layer[e[:, 1]]]}
    links = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    graph.cache["door_links"] = links
    return links


def csr_with_room_links(graph: SceneGraph) -> tuple[np.ndarray, np.ndarray]:
    """`graph.csr()` of the graph's edges plus its `door_links`; cached (do not modify)."""
    if "csr_room_links" in graph.cache:
        return graph.cache["csr_room_links"]
    n = graph.num_nodes
    edges = np.concatenate([graph.edges, door_links(graph)])
    src = np.concatenate([edges[:, 0], edges[:, 1]])
    dst = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.lexsort((dst, src))
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
    graph.cache["csr_room_links"] = (indptr, dst[order].astype(np.int64))
    return graph.cache["csr_room_links"]


class RoomMemory:
    """Which rooms the robot entered this episode, by node id (kept across live
    snapshots, whose rows differ), and the visited fraction of each room."""

    def __init__(self) -> None:
        self.entered_ids = np.zeros(0, dtype=np.uint64)
        self.bind(None, None)

    def bind(self, graph: SceneGraph | None, pos_xy: np.ndarray | None) -> None:
        """A new graph (episode start or snapshot); `pos_xy` float[N, 2] as observed."""
        self.graph = graph
        if graph is None:
            return
        self._place_rows = np.flatnonzero(graph.layer == PLACES)
        self._place_xy = pos_xy[self._place_rows]
        self._pr, self._ro = graph.linked(PLACES, ROOMS)
        self.entered = np.isin(graph.ids, self.entered_ids) & (graph.layer == ROOMS)

    def enter(self, x: float, y: float, memory: bool = True) -> None:
        """The robot is at (x, y): its room (that of the nearest place) is entered; without
        `memory` only the current room counts."""
        if not memory:
            self.entered[:] = False
        rooms = np.zeros(0, dtype=np.int64)
        if self._place_rows.size:
            d2 = (self._place_xy[:, 0] - x) ** 2 + (self._place_xy[:, 1] - y) ** 2
            rooms = self._ro[self._pr == self._place_rows[int(np.argmin(d2))]]
        if not memory:
            self.entered[rooms] = True
            self.entered_ids = self.graph.ids[self.entered]
        elif rooms.size and not self.entered[rooms].all():
            self.entered[rooms] = True
            self.entered_ids = np.union1d(self.entered_ids, self.graph.ids[rooms])

    def visited_fraction(self, observed: np.ndarray, traversed: np.ndarray) -> np.ndarray:
        """float32[N]: per room, traversed / observed places of it (0 with none observed)."""
        n = self.graph.num_nodes
        seen = observed[self._pr]
        total = np.bincount(self._ro[seen], minlength=n)
        done = np.bincount(self._ro[seen & traversed[self._pr]], minlength=n)
        return (done / np.maximum(total, 1)).astype(np.float32)
