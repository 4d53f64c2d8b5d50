"""Synthetic graph observations for the GCN's tests and benchmark.

Random office-like scene graphs of 50-400 nodes, independent of the simulator, laid out
as docs/interfaces.md says (8 action nodes first, self loops explicit, each undirected
edge both ways, `edge_weight` = the GCN coefficients of the full graph as PyG's
`gcn_norm` with self loops computes them), so the network can be tested on sizes and
shapes no office produces. `prune_k_hop` is a plain independent K-hop pruning, the
oracle the tests hold `dsg_node.prune` and the batched GCN against.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from dsg_node.observation import (
    F_BBOX,
    F_CATEGORY,
    F_CLASS,
    F_ESDF,
    F_TRAVERSED,
    NULL_VALUE,
    NUM_FEATURES,
    ObservationConfig,
    extra_features,
)
from dsg_node.prune import gcn_coefficients  # the one GCN normalisation
from dsgnav.labels import OBJECT_CLASSES, ROOM_CLASSES
from dsgnav.layers import ACTION, OBJECTS, PLACES, ROOMS


@dataclass
class SyntheticObservation:
    """Field-for-field the `GraphObservation` of docs/interfaces.md."""

    features: np.ndarray
    edge_index: np.ndarray
    edge_weight: np.ndarray
    num_action_nodes: int
    node_layer: np.ndarray
    node_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint64))
    step: int = 0
    pruned: bool = False


def _undirected_with_self_loops(
    pairs: np.ndarray, num_nodes: int, rng: np.random.Generator
) -> np.ndarray:
    """Both directions of each pair plus one self loop per node, deduplicated, shuffled."""
    loops = np.repeat(np.arange(num_nodes, dtype=np.int64)[:, None], 2, axis=1)
    both = np.concatenate([pairs, pairs[:, ::-1], loops]).astype(np.int64)
    both = np.unique(both, axis=0)
    both = both[rng.permutation(len(both))]
    return np.ascontiguousarray(both.T)


def synthetic_observation(
    rng: np.random.Generator,
    num_nodes: int | None = None,
    action_layer: bool = True,
    config: ObservationConfig | None = None,
) -> SyntheticObservation:
    """One random office-like graph observation (places on a floor, rooms, objects), with
    the optional columns `config` switches on (drawn last: the paper's 10 columns, and the
    draws they take, are those of the default config)."""
    n = int(num_nodes if num_nodes is not None else rng.integers(50, 401))
    a = ObservationConfig.num_action_nodes if action_layer else 0
    n_dsg = n - a
    n_rooms = max(1, n_dsg // 25)
    n_places = max(2, int(0.6 * (n_dsg - n_rooms)))
    n_objects = n_dsg - n_rooms - n_places
    side = np.sqrt(n_places * 2.0)  # ~1.4 m between neighbouring places
    places = rng.uniform(0.0, side, (n_places, 2))
    robot = places[rng.integers(n_places)] + rng.normal(0, 0.3, 2)
    # place-place edges between places closer than 2 m
    d = np.linalg.norm(places[:, None] - places[None], axis=-1)
    pi, pj = np.nonzero(np.triu(d < 2.0, 1))
    # rooms: a grid of square cells over the floor, each room parents its places
    cells = int(np.ceil(np.sqrt(n_rooms)))
    cell = np.minimum((places / (side / cells + 1e-9)).astype(np.int64), cells - 1)
    room_of_place = (cell[:, 0] * cells + cell[:, 1]) % n_rooms
    rooms = np.stack(
        [
            places[room_of_place == r].mean(0)
            if (room_of_place == r).any()
            else rng.uniform(0, side, 2)
            for r in range(n_rooms)
        ]
    )
    objects = places[rng.integers(n_places, size=n_objects)] + rng.normal(0, 0.5, (n_objects, 2))
    obj_place = np.argmin(np.linalg.norm(objects[:, None] - places[None], axis=-1), axis=1)
    # node order: action nodes, objects, places, rooms
    o0, p0 = a, a + n_objects
    r0 = p0 + n_places
    pairs = [
        np.stack([p0 + pi, p0 + pj], 1),
        np.stack([r0 + room_of_place, p0 + np.arange(n_places)], 1),
        np.stack([o0 + np.arange(n_objects), p0 + obj_place], 1),
    ]
    if n_rooms > 1:
        pairs.append(np.stack([r0 + np.arange(n_rooms - 1), r0 + np.arange(1, n_rooms)], 1))
    xy = np.concatenate([objects, places, rooms])
    if a:
        ang = np.arange(a) * (2 * np.pi / a)
        act = robot + np.stack([np.cos(ang), np.sin(ang)], 1)
        xy = np.concatenate([act, xy])
        da = np.linalg.norm(act[:, None] - xy[None, a:r0], axis=-1)
        ai, aj = np.nonzero(da < 1.0)
        pairs.append(np.stack([ai, a + aj], 1))
    edge_index = _undirected_with_self_loops(np.concatenate(pairs), n, rng)
    layer = np.concatenate(
        [
            np.full(a, ACTION),
            np.full(n_objects, OBJECTS),
            np.full(n_places, PLACES),
            np.full(n_rooms, ROOMS),
        ]
    )
    extra = extra_features(config) if config is not None else ()
    feats = np.full((n, NUM_FEATURES + len(extra)), NULL_VALUE, np.float32)
    feats[:, 0:2] = xy - robot
    feats[:, 2] = np.where(layer == ROOMS, 1.5, 0.0)
    is_obj = layer == OBJECTS
    feats[is_obj, F_BBOX] = rng.uniform(0.3, 2.0, (n_objects, 3))
    feats[:, F_CATEGORY] = layer
    # class column: indices into the object / room class tuples (any values do here)
    feats[:, F_CLASS] = np.where(
        layer == OBJECTS,
        rng.integers(0, len(OBJECT_CLASSES), n),
        np.where(layer == ROOMS, rng.integers(0, len(ROOM_CLASSES), n), NULL_VALUE),
    )
    feats[:, F_TRAVERSED] = rng.random(n) < 0.3
    feats[:, F_ESDF] = np.where(is_obj, 0.0, rng.uniform(0.1, 2.0, n))
    feats[layer == ROOMS, F_ESDF] = np.nan
    on = {
        "frontier": layer == PLACES,
        "entered": layer == ROOMS,
        "visited_fraction": layer == ROOMS,
    }
    for k, name in enumerate(extra):
        rows = on[name]
        draw = rng.random(int(rows.sum()))
        feats[rows, NUM_FEATURES + k] = draw if name == "visited_fraction" else draw < 0.3
    return SyntheticObservation(
        features=feats,
        edge_index=edge_index,
        edge_weight=gcn_coefficients(edge_index, n),
        num_action_nodes=a,
        node_layer=layer.astype(np.uint8),
        node_ids=np.where(layer == ACTION, 0, np.arange(n)).astype(np.uint64),
    )


def synthetic_observations(
    count: int,
    seed: int = 0,
    action_layer: bool = True,
    config: ObservationConfig | None = None,
) -> list[SyntheticObservation]:
    """`count` independent observations from one seeded generator."""
    rng = np.random.default_rng(seed)
    return [
        synthetic_observation(rng, action_layer=action_layer, config=config) for _ in range(count)
    ]


def prune_k_hop(obs, hops: int = 3):
    """Keep the nodes within `hops` of an action node, with the full graph's coefficients.

    After `hops` GCN layers the action-node embeddings of the pruned graph equal those of
    the full one: every node whose value they depend on keeps all of its in-edges.
    """
    a = int(obs.num_action_nodes)
    if a == 0:
        return obs
    n = obs.features.shape[0]
    src, dst = obs.edge_index
    keep = np.zeros(n, bool)
    keep[:a] = True
    for _ in range(hops):
        keep[dst[keep[src]]] = True
    edge_keep = keep[src] & keep[dst]
    new_id = np.cumsum(keep) - 1
    return replace(
        obs,
        features=obs.features[keep],
        edge_index=new_id[obs.edge_index[:, edge_keep]],
        edge_weight=obs.edge_weight[edge_keep],
        node_layer=obs.node_layer[keep],
        node_ids=obs.node_ids[keep] if len(obs.node_ids) == n else obs.node_ids,
        pruned=True,
    )
