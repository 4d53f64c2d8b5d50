"""Exact receptive-field pruning: a GCN on the pruned graph equals GCNConv on the full one."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from dsg_synthetic import office

from dsg_node.observation import ObservationBuilder, ObservationConfig
from dsg_node.prune import gcn_coefficients
from dsgnav_lab.coverage_walk import coverage_walk


def episode_states(n_states: int = 120):
    """(full, pruned) observation pairs at random steps of several episodes and offices."""
    rng = np.random.default_rng(0)
    pairs = []
    for ep in range(6):
        g, fs = office(ep % 3)
        cfg = ObservationConfig(position_noise_sd=0.2 * (ep % 2), no_hierarchy=ep % 3 == 2)
        full, pruned = ObservationBuilder(), ObservationBuilder()
        full.reset(g, fs, seed=ep, config=dataclasses.replace(cfg, prune=False))
        pruned.reset(g, fs, seed=ep, config=cfg)
        poses = coverage_walk(g, 200, seed=ep)
        keep = set(rng.choice(200, n_states // 6, replace=False).tolist())
        for t, p in enumerate(poses):
            a, b = full.observe(*p), pruned.observe(*p)
            if t in keep:
                pairs.append((a, b))
    return pairs


def test_pruned_gcn_equals_full_gcnconv():
    """3 GCN layers + ReLU: action-node outputs equal to 1e-5 on >= 100 random states."""
    from torch_geometric.nn import GCNConv

    torch.manual_seed(0)
    dims = [10, 64, 64, 64]
    shapes = list(zip(dims[:-1], dims[1:], strict=True))
    ref = [GCNConv(i, o) for i, o in shapes]  # defaults: adds self loops, normalises
    ours = [GCNConv(i, o, normalize=False, add_self_loops=False) for i, o in shapes]
    for r, o in zip(ref, ours, strict=True):
        torch.nn.init.normal_(r.bias)  # non-zero bias, so that a missing edge cannot hide
        o.load_state_dict(r.state_dict())
    pairs = episode_states()
    assert len(pairs) >= 100
    reduced = 0
    for full, pruned in pairs:
        assert not full.pruned and pruned.pruned
        assert np.allclose(full.edge_weight, gcn_coefficients(full.edge_index, full.num_nodes))
        a = full.num_action_nodes
        assert np.array_equal(full.features[:a], pruned.features[:a])
        x_full = torch.from_numpy(full.features)
        x_pr = torch.from_numpy(pruned.features)
        ei_full = torch.from_numpy(full.edge_index)
        ei_pr = torch.from_numpy(pruned.edge_index)
        w_pr = torch.from_numpy(pruned.edge_weight)
        with torch.no_grad():
            for r, o in zip(ref, ours, strict=True):
                x_full = torch.relu(r(x_full, ei_full))
                x_pr = torch.relu(o(x_pr, ei_pr, w_pr))
        assert torch.allclose(x_full[:a], x_pr[:a], atol=1e-5, rtol=0)
        reduced += pruned.num_nodes < full.num_nodes
    assert reduced > len(pairs) // 2  # pruning actually removes nodes


def test_pruned_observation_reports_full_graph_size():
    """A pruned observation carries the node and edge counts of the unpruned one."""
    import numpy as np

    from dsg_node.observation import ObservationBuilder, ObservationConfig
    from dsgnav_lab.scenes import observation_inputs

    graph, free = observation_inputs("office-1")
    full, pruned = ObservationBuilder(ObservationConfig(prune=False)), ObservationBuilder()
    full.reset(graph, free, 0)
    pruned.reset(graph, free, 0)
    rng = np.random.default_rng(0)
    pose = np.array(graph.position[np.flatnonzero(graph.layer == 3)[0], :2])
    for _ in range(5):
        a, b = full.observe(pose[0], pose[1], 0.3), pruned.observe(pose[0], pose[1], 0.3)
        assert b.pruned and b.num_nodes <= a.num_nodes
        assert (b.full_num_nodes, b.full_num_edges) == (a.num_nodes, a.edge_index.shape[1])
        pose = pose + rng.normal(0, 0.3, 2)


def test_hop_distances_walk_a_subgraph_as_its_own_csr():
    """The one BFS (observation pruning, GCN layer plan): capped hop counts, the same on a
    subgraph given by row and column maps as on that subgraph's own CSR."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    from dsg_node.prune import hop_distances

    rng = np.random.default_rng(3)
    n, max_hops = 300, 3
    e = rng.integers(0, n, size=(500, 2))
    full = csr_matrix((np.ones(1000), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), (n, n))
    sel = np.flatnonzero(rng.random(n) < 0.6)
    local = np.full(n, -1, np.int64)
    local[sel] = np.arange(sel.size)
    sub = full[sel][:, sel].tocsr()
    sources = rng.choice(sel.size, 8)
    want = shortest_path(sub, unweighted=True, indices=sources).min(axis=0)
    want = np.minimum(want, max_hops + 1).astype(np.int64)
    own = hop_distances(
        sub.indptr.astype(np.int64), sub.indices.astype(np.int64), sources, max_hops
    )
    mapped = hop_distances(
        full.indptr.astype(np.int64), full.indices.astype(np.int64), sources, max_hops, sel, local
    )
    assert np.array_equal(own, want) and np.array_equal(mapped, want)
    assert (want <= max_hops).sum() > sources.size  # the walk went somewhere
