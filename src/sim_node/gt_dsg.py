"""The ground-truth 3D Dynamic Scene Graph of a scene, as Section 3.1 of the paper, in spark_dsg.

Layers: 2 objects `O<i>` (class label, 3D bounding box), 3 places `p<i>` (free-space
nodes with clearance `distance`; place-place edges where the straight line is free,
weight = minimum clearance along it), 4 rooms `R<i>` (centroid, bounding box, class),
5 one building `B0`. Interlayer edges: place -> each object nearest to it (the object's
nearest place in its room), room -> its places, building -> every room. Label names are
in the graph's labelspace metadata for layers 2 and 4 (ids of `dsgnav.labels`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dsgnav.labels import CLASS_IDS, CLASS_NAMES, OBJECT_CLASSES, ROOM_CLASSES, UNKNOWN, UNKNOWN_ID
from dsgnav.layers import BUILDINGS, OBJECTS, PLACES, ROOMS
from sim_node.layout import CEILING_M

if TYPE_CHECKING:  # the scene builds its graph lazily through this module: no runtime cycle
    from sim_node.scene import Scene

PLACE_Z = 0.7  # height of place, room and building nodes (m)


def _labelspace(names: tuple[str, ...]):
    import spark_dsg as sd

    ids = {UNKNOWN_ID: UNKNOWN}
    ids.update({CLASS_IDS[n]: n for n in names})
    return sd.Labelspace(ids)


def _bbox(lo, hi):
    import spark_dsg as sd

    lo = np.asarray(lo, dtype=np.float32)
    hi = np.asarray(hi, dtype=np.float32)
    return sd.BoundingBox(hi - lo, 0.5 * (lo + hi))


def build_gt_dsg(scene: Scene):
    """Build the spark_dsg DynamicSceneGraph of `scene` (see the module docstring)."""
    import spark_dsg as sd

    G = sd.DynamicSceneGraph()
    for o in scene.objects:
        a = sd.ObjectNodeAttributes()
        a.position = np.array(o.center, dtype=np.float64)
        a.semantic_label = o.label
        a.name = o.kind
        a.bounding_box = _bbox(o.box_min, o.box_max)
        G.add_node(OBJECTS, sd.NodeSymbol("O", o.index), a)
    for i, (xy, dist) in enumerate(zip(scene.place_xy, scene.place_distance, strict=True)):
        a = sd.PlaceNodeAttributes()
        a.position = np.array([xy[0], xy[1], PLACE_Z])
        a.distance = float(dist)
        a.semantic_label = int(scene.rooms[scene.place_room[i]].label)
        G.add_node(PLACES, sd.NodeSymbol("p", i), a)
    for (i, j), w in zip(scene.place_edges, scene.place_edge_weight, strict=True):
        e = sd.EdgeAttributes()
        e.weighted = True
        e.weight = float(w)
        G.insert_edge(sd.NodeSymbol("p", int(i)), sd.NodeSymbol("p", int(j)), e)
    for r in scene.rooms:
        a = sd.RoomNodeAttributes()
        cx, cy = r.centroid
        a.position = np.array([cx, cy, PLACE_Z])
        a.semantic_label = r.label
        a.name = r.kind
        a.bounding_box = _bbox((r.x0, r.y0, 0.0), (r.x1, r.y1, CEILING_M))
        G.add_node(ROOMS, sd.NodeSymbol("R", r.index), a)
    b = sd.SemanticNodeAttributes()
    b.position = np.array([*np.mean([r.centroid for r in scene.rooms], axis=0), PLACE_Z])
    b.name = "building"
    G.add_node(BUILDINGS, sd.NodeSymbol("B", 0), b)
    for o in scene.objects:
        G.insert_edge(
            sd.NodeSymbol("p", int(scene.object_place[o.index])), sd.NodeSymbol("O", o.index)
        )
    for i, room in enumerate(scene.place_room):
        G.insert_edge(sd.NodeSymbol("R", int(room)), sd.NodeSymbol("p", i))
    for r in scene.rooms:
        G.insert_edge(sd.NodeSymbol("B", 0), sd.NodeSymbol("R", r.index))
    G.set_labelspace(_labelspace(OBJECT_CLASSES), OBJECTS, 0)
    G.set_labelspace(_labelspace(ROOM_CLASSES), ROOMS, 0)
    G.metadata.add(
        {
            "scene": scene.name,
            "floor_area_m2": float(scene.floor_area_m2),
            "resolution": float(scene.resolution),
            "origin": [float(scene.origin[0]), float(scene.origin[1])],
            "class_names": list(CLASS_NAMES),
            "source": "dsgnav sim_node ground truth",
        }
    )
    return G
