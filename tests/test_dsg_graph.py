"""SceneGraph: spark_dsg conversion, real Hydra graphs, label table and label maps."""

from __future__ import annotations

import numpy as np
import pytest
from dsg_synthetic import office

from dsg_node.dsg import SceneGraph
from dsg_node.labels import LabelMap
from dsgnav.labels import CLASS_IDS, CLASS_NAMES, UNKNOWN_ID
from dsgnav.layers import OBJECTS, PLACES, ROOMS


def test_apartment_loads_without_agents(hydra_apartment):
    """The Hydra apartment: 7 objects, 185 places, 1 room, 1 building; agent poses skipped."""
    g = SceneGraph.load(hydra_apartment)
    assert np.bincount(g.layer, minlength=6)[2:].tolist() == [7, 185, 1, 1]
    assert g.num_edges == 396 + 135 + 7 + 1
    assert np.all(np.isfinite(g.clearance[g.layer == PLACES]))
    room = g.layer == ROOMS
    assert np.isnan(g.bbox[room]).all()  # its bounding box is invalid
    assert (g.semantic[room] == UNKNOWN_ID).all()  # no labelspace: unknown
    assert g.position[g.layer == PLACES, 2].min() > 1.0  # another floor height, kept


def test_binary_round_trip_keeps_everything():
    """to_binary -> from_binary gives back the same arrays (labels by labelspace name)."""
    g, _ = office(0)
    h = SceneGraph.from_binary(g.to_binary())
    perm = np.array([h.index[int(i)] for i in g.ids])  # row of each of g's nodes in h
    assert np.array_equal(h.ids[perm], g.ids) and np.array_equal(h.layer[perm], g.layer)
    pairs = {tuple(sorted(e)) for e in perm[g.edges].tolist()}
    assert pairs == {tuple(e) for e in h.edges.tolist()}
    assert np.allclose(h.position[perm], g.position)
    assert np.array_equal(h.semantic[perm], g.semantic)
    obj = g.layer == OBJECTS
    assert np.allclose(h.bbox[perm][obj], g.bbox[obj])
    place = g.layer == PLACES
    assert np.allclose(h.clearance[perm][place], g.clearance[place])


def test_places_in_no_room_are_kept():
    """The synthetic office has places without a room edge; they stay in the graph."""
    g, _ = office(0)
    pr, _ = g.linked(PLACES, ROOMS)
    places = np.flatnonzero(g.layer == PLACES)
    assert np.setdiff1d(places, pr).size > 0


def test_label_map_yaml(tmp_path):
    """A YAML label map maps source ids and labelspace names to our classes, else unknown."""
    path = tmp_path / "labels.yaml"
    path.write_text("names: {couch: sofa}\nids: {7: desk}\n")
    m = LabelMap.load(path)
    assert m.lookup(7, "whatever") == CLASS_IDS["desk"]
    assert m.lookup(3, "couch") == CLASS_IDS["sofa"]
    assert m.lookup(3, "Trash Can") == CLASS_IDS["trash_can"]
    assert m.lookup(3, "spaceship") == UNKNOWN_ID
    assert m.lookup(3, None) == UNKNOWN_ID
    assert CLASS_NAMES[0] == "unknown"
    with pytest.raises(ValueError):
        LabelMap(names={"couch": "not_a_class"})


def test_labelspace_names_are_mapped(hydra_apartment):
    """An object whose label id is named in a labelspace maps by that name."""
    import spark_dsg as sd

    G = sd.DynamicSceneGraph.load(str(hydra_apartment))  # noqa: N806
    G.set_labelspace(sd.Labelspace({5: "couch"}), 2)
    g = SceneGraph.from_spark(G, LabelMap(names={"couch": "sofa"}))
    obj = g.semantic[g.layer == OBJECTS]
    assert (obj == CLASS_IDS["sofa"]).sum() >= 1
