"""Ground-truth DSG: layers, attributes, label names, and the spark_dsg file round trip."""

from __future__ import annotations

import numpy as np
import spark_dsg as sd

from dsgnav.labels import CLASS_NAMES
from sim_node.scene import load_scene


def _layer_ids(G, layer):
    return sorted(n.id.value for n in G.get_layer(layer).nodes)


def test_dsg_layers_and_attributes():
    """Objects, places, rooms and one building carry the scene's values and link upward."""
    s = load_scene("office-3")
    G = s.gt_dsg()
    assert G.get_layer(2).num_nodes() == len(s.objects)
    assert G.get_layer(3).num_nodes() == len(s.place_xy)
    assert G.get_layer(4).num_nodes() == len(s.rooms)
    assert G.get_layer(5).num_nodes() == 1
    assert G.get_layer(3).num_edges() == len(s.place_edges)
    p = G.get_node(sd.NodeSymbol("p", 5)).attributes
    assert np.isclose(p.distance, s.place_distance[5])
    assert np.allclose(p.position[:2], s.place_xy[5])
    room = G.get_node(sd.NodeSymbol("R", 2))
    assert room.attributes.semantic_label == s.rooms[2].label
    assert room.has_parent() and room.get_parent() == sd.NodeSymbol("B", 0).value
    children = set(room.children())
    mine = {sd.NodeSymbol("p", i).value for i in np.flatnonzero(s.place_room == 2)}
    assert children == mine
    o = G.get_node(sd.NodeSymbol("O", 0))
    assert o.get_parent() == sd.NodeSymbol("p", int(s.object_place[0])).value
    bb = o.attributes.bounding_box
    assert np.allclose(bb.world_P_center, s.objects[0].center, atol=1e-5)
    for e in G.get_layer(3).edges:
        assert 0.125 <= e.info.weight


def test_dsg_labelspace_names():
    """Label ids map to the contract's class names through the labelspace metadata."""
    G = load_scene("office-1").gt_dsg()
    objects = G.get_labelspace(2, 0).labels_to_names
    rooms = G.get_labelspace(4, 0).labels_to_names
    assert {"desk", "chair", "conference_table", "box"} <= set(objects.values())
    assert set(rooms.values()) == {
        "unknown",
        "office",
        "conference_room",
        "hallway",
        "bathroom",
        "break_room",
        "storage_room",
    }
    for n in G.get_layer(2).nodes:
        assert objects[n.attributes.semantic_label] == n.attributes.name
    assert G.metadata.get()["class_names"] == list(CLASS_NAMES)


def test_dsg_file_and_binary_round_trip(tmp_path):
    """The DSG saved as .json loads back through spark_dsg with the same nodes and edges."""
    s = load_scene("gen-21")
    G = s.gt_dsg()
    path = tmp_path / "dsg.json"
    G.save(str(path))
    H = sd.DynamicSceneGraph.load(str(path))
    B = sd.DynamicSceneGraph.from_binary(s.gt_dsg_binary())
    for other in (H, B):
        assert other.num_nodes() == G.num_nodes() and other.num_edges() == G.num_edges()
        for layer in (2, 3, 4, 5):
            assert _layer_ids(other, layer) == _layer_ids(G, layer)
    assert np.isclose(H.get_node(sd.NodeSymbol("p", 3)).attributes.distance, s.place_distance[3])
    assert H.get_labelspace(4, 0).labels_to_names == G.get_labelspace(4, 0).labels_to_names
