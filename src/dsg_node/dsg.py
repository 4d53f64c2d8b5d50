"""The 3D scene graph as arrays (paper Sec. 3.1): the layers the graph observation uses.

`SceneGraph` keeps one row per node of layers 2 (objects), 3 (places), 4 (rooms) and 5
(buildings) and one row per undirected edge, intra- or inter-layer, as plain numpy arrays,
so that the per-step reveal and observation work on index arrays instead of spark_dsg
objects. The mesh (layer 1) is never read; agent poses (layer 2, partition != 0, symbol
`a`) and any other partition or layer are skipped.

Real graphs are taken as they come: a place in no room just has no room edge, a room with
no label gets class `unknown`, an invalid bounding box is NaN, and positions keep their z
(other floor heights): the observation works in the x-y plane of the free space.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dsg_node.labels import LabelMap
from dsgnav.labels import CLASS_NAMES, OBJECT_CLASS_IDS, ROOM_CLASS_IDS, UNKNOWN_ID
from dsgnav.layers import BUILDINGS, OBJECTS, PLACES, ROOMS

KEPT_LAYERS = (OBJECTS, PLACES, ROOMS, BUILDINGS)
NO_CLASS = -1  # semantic class of nodes that have none (places, buildings)


@dataclass(eq=False)
class SceneGraph:
    """Struct-of-arrays DSG. Row order is the order of the source graph's nodes."""

    ids: np.ndarray  # uint64[N] spark_dsg NodeSymbol values
    layer: np.ndarray  # uint8[N] 2 object, 3 place, 4 room, 5 building
    position: np.ndarray  # float64[N, 3] map frame, metres
    bbox: np.ndarray  # float32[N, 3] bounding box dimensions; NaN where none or invalid
    semantic: np.ndarray  # int16[N] our class id (dsgnav.labels); -1 for places/buildings
    clearance: np.ndarray  # float32[N] place `distance` (metres); NaN for other layers
    edges: np.ndarray  # int64[M, 2] row indices, each undirected edge once, i < j
    index: dict[int, int] = field(default_factory=dict, repr=False)  # node id -> row
    cache: dict = field(default_factory=dict, repr=False, compare=False)  # derived arrays

    def __post_init__(self) -> None:
        if not self.index:
            self.index = {int(v): i for i, v in enumerate(self.ids)}

    @property
    def num_nodes(self) -> int:
        return int(self.ids.shape[0])

    @property
    def num_edges(self) -> int:
        return int(self.edges.shape[0])

    def edge_is_interlayer(self) -> np.ndarray:
        """bool[M]: True for edges between two layers (e.g. object-place, place-room)."""
        return self.layer[self.edges[:, 0]] != self.layer[self.edges[:, 1]]

    def csr(self) -> tuple[np.ndarray, np.ndarray]:
        """Symmetric adjacency in CSR form (indptr int64[N+1], indices int64[2M]), sorted;
        computed once per graph (the arrays are shared: do not modify them)."""
        if "csr" in self.cache:
            return self.cache["csr"]
        n = self.num_nodes
        src = np.concatenate([self.edges[:, 0], self.edges[:, 1]])
        dst = np.concatenate([self.edges[:, 1], self.edges[:, 0]])
        order = np.lexsort((dst, src))
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
        self.cache["csr"] = (indptr, dst[order].astype(np.int64))
        return self.cache["csr"]

    def linked(self, from_layer: int, to_layer: int) -> tuple[np.ndarray, np.ndarray]:
        """Inter-layer edges as (row in `from_layer`, row in `to_layer`) index pairs."""
        a, b = self.edges[:, 0], self.edges[:, 1]
        la, lb = self.layer[a], self.layer[b]
        fwd = (la == from_layer) & (lb == to_layer)
        bwd = (lb == from_layer) & (la == to_layer)
        return np.concatenate([a[fwd], b[bwd]]), np.concatenate([b[fwd], a[bwd]])

    # ---- spark_dsg conversion -------------------------------------------------------------

    @classmethod
    def from_spark(cls, G, label_map: LabelMap | None = None) -> SceneGraph:  # noqa: N803
        """Read a `spark_dsg.DynamicSceneGraph` (objects, places, rooms, buildings)."""
        label_map = label_map or LabelMap()
        spaces = {}
        for lid in (OBJECTS, ROOMS):
            try:
                spaces[lid] = dict(G.get_labelspace(lid, 0).labels_to_names)
            except Exception:  # noqa: BLE001 - graphs without labelspace metadata
                spaces[lid] = {}
        ids, layers, pos, bbox, sem, clear = [], [], [], [], [], []
        for lid in KEPT_LAYERS:
            if not G.has_layer(lid):
                continue
            for node in G.get_layer(lid).nodes:
                if node.id.category == "a":
                    continue  # agent poses share layer 2 in some graphs
                a = node.attributes
                ids.append(node.id.value)
                layers.append(lid)
                pos.append(np.asarray(a.position, dtype=np.float64))
                box = getattr(a, "bounding_box", None)
                if lid == OBJECTS and box is not None and box.is_valid():
                    bbox.append(np.asarray(box.dimensions, dtype=np.float32))
                else:
                    bbox.append(np.full(3, np.nan, dtype=np.float32))
                if lid in (OBJECTS, ROOMS):
                    label = int(getattr(a, "semantic_label", a.NO_SEMANTIC_LABEL))
                    name = spaces[lid].get(label)
                    cid = label_map.lookup(label, name) if label != a.NO_SEMANTIC_LABEL else 0
                    kind = OBJECT_CLASS_IDS if lid == OBJECTS else ROOM_CLASS_IDS
                    sem.append(cid if cid in kind else UNKNOWN_ID)
                else:
                    sem.append(NO_CLASS)
                d = float(getattr(a, "distance", np.nan)) if lid == PLACES else np.nan
                clear.append(d)
        index = {v: i for i, v in enumerate(ids)}
        pairs = set()
        for e in G.edges:
            i, j = index.get(e.source), index.get(e.target)
            if i is None or j is None or i == j:
                continue
            pairs.add((min(i, j), max(i, j)))
        edges = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
        return cls(
            ids=np.array(ids, dtype=np.uint64),
            layer=np.array(layers, dtype=np.uint8),
            position=np.array(pos, dtype=np.float64).reshape(-1, 3),
            bbox=np.array(bbox, dtype=np.float32).reshape(-1, 3),
            semantic=np.array(sem, dtype=np.int16),
            clearance=np.array(clear, dtype=np.float32),
            edges=edges,
            index=index,
        )

    @classmethod
    def from_binary(cls, payload: bytes, label_map: LabelMap | None = None) -> SceneGraph:
        """Read a spark_dsg binary (what `hydra_msgs/DsgUpdate.layer_contents` carries)."""
        import spark_dsg

        return cls.from_spark(spark_dsg.DynamicSceneGraph.from_binary(payload), label_map)

    @classmethod
    def load(cls, path: str | Path, label_map: LabelMap | None = None) -> SceneGraph:
        """Read a spark_dsg .json (or binary) file."""
        import spark_dsg

        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no scene graph file {path}")
        return cls.from_spark(spark_dsg.DynamicSceneGraph.load(str(path)), label_map)

    def to_spark(self):
        """Write a `spark_dsg.DynamicSceneGraph`; labels are our class ids, named in the
        graph's labelspace metadata so that `from_spark` reads them back by name."""
        import spark_dsg as sd

        G = sd.DynamicSceneGraph()  # noqa: N806
        for i in range(self.num_nodes):
            lid = int(self.layer[i])
            if lid == OBJECTS:
                a = sd.ObjectNodeAttributes()
            elif lid == PLACES:
                a = sd.PlaceNodeAttributes()
                a.distance = float(self.clearance[i])
            elif lid == ROOMS:
                a = sd.RoomNodeAttributes()
            else:
                a = sd.SemanticNodeAttributes()
            a.position = self.position[i].astype(np.float64)
            if lid in (OBJECTS, ROOMS):
                a.semantic_label = int(self.semantic[i])
            if lid == OBJECTS and np.all(np.isfinite(self.bbox[i])):
                a.bounding_box = sd.BoundingBox(
                    self.bbox[i].astype(np.float32), self.position[i].astype(np.float32)
                )
            G.add_node(lid, sd.NodeSymbol(int(self.ids[i])), a)
        for i, j in self.edges:
            G.insert_edge(sd.NodeSymbol(int(self.ids[i])), sd.NodeSymbol(int(self.ids[j])))
        names = dict(enumerate(CLASS_NAMES))
        G.set_labelspace(sd.Labelspace(names), OBJECTS)
        G.set_labelspace(sd.Labelspace(names), ROOMS)
        return G

    def to_binary(self) -> bytes:
        """spark_dsg binary payload of `to_spark()`."""
        return self.to_spark().to_binary()
