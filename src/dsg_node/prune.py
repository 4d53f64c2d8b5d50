"""Exact receptive-field pruning of the graph observation (the policy reads only the action
nodes after K GCN layers, paper Sec. 3.3).

After K layers the action-node outputs depend only on the nodes within K hops of them and
on the GCN normalisation coefficients of those nodes' edges. The coefficients
1/sqrt(deg_i deg_j) need the FULL graph's degrees (self loop counted), so we compute them
on the full observation graph and then keep only the K-hop subgraph: a GCN run on the
pruned graph with these fixed weights equals the full-graph GCN at the action nodes.

`assemble_observation_graph` does both in one pass over the DSG's CSR adjacency, without
ever materialising the full observation graph's edge list when pruning. Its hop count,
`hop_distances`, is also the policy's: the GCN plans each layer's rows with it.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def hop_distances(indptr, indices, sources, max_hops, rows=None, node_of=None):
    """Hops from every node to its nearest source (multi-source BFS), walked no further than
    `max_hops`: the receptive field of the action nodes, for the observation's pruning and
    for the policy's per-layer plan (a batch of graphs as one block-diagonal CSR).

    The graph is a CSR adjacency (node i's neighbours: the columns of row i), or a subgraph
    of one given by `rows` and `node_of`: node u is CSR row rows[u], column j is node
    node_of[j] (-1: outside, never entered). That walks the observed part of the DSG in its
    own numbering without building its CSR.

    Args:
        indptr, indices: CSR adjacency, int64[R + 1] and int64[nnz].
        sources: int64 nodes at hop 0 (repeats allowed).
        max_hops: >= 0; no node is expanded beyond it.
        rows: int64[N] CSR row of each node, node_of: int64[R] node of each CSR column; both
            None for the whole graph (N = R).

    Returns:
        int64[N]: the hop count, max_hops + 1 for a node farther or unreachable.
    """
    n = indptr.shape[0] - 1 if rows is None else rows.shape[0]
    dist = np.full(n, max_hops + 1, np.int64)
    queue = np.empty(n, np.int64)
    head = tail = 0
    for i in sources:
        if dist[i] != 0:
            dist[i] = 0
            queue[tail] = i
            tail += 1
    while head < tail:
        i = queue[head]
        head += 1
        if dist[i] >= max_hops:
            continue
        r = i if rows is None else rows[i]
        for k in range(indptr[r], indptr[r + 1]):
            j = indices[k] if node_of is None else node_of[indices[k]]
            if j >= 0 and dist[j] > dist[i] + 1:
                dist[j] = dist[i] + 1
                queue[tail] = j
                tail += 1
    return dist


@njit(cache=True)
def assemble_observation_graph(
    sel,
    local,
    indptr,
    indices,
    num_action,
    act_src,
    act_dst,
    hops,
    prune,
):
    """Edges (self loops included, both directions) and full-graph GCN weights.

    Args:
        sel: int64[S] graph rows of the observed DSG nodes, ascending.
        local: int64[N] graph row -> position in `sel` (or -1); only rows of `sel` are read.
        indptr, indices: symmetric CSR adjacency of the whole source DSG.
        num_action: A, the action nodes (observation rows 0..A-1).
        act_src, act_dst: action-layer edges, action node k -> position in `sel`.
        hops: K; prune: keep only nodes within K hops of an action node.

    Returns:
        keep: int64[n] observation-graph nodes kept (0..A-1 action, A + s for sel[s]),
        edge_index: int64[2, E] in new numbering (row 0 source, row 1 target), grouped by
            target with its self loop first; edge_weight: float32[E];
        full_edges: directed edges of the full observation graph, self loops included
            (what the message reports as `full_num_edges` when pruned).
    """
    s_count = sel.shape[0]
    n_full = num_action + s_count
    # full-graph degree (self loop included) and per-node action adjacency (CSR by DSG node)
    deg = np.ones(n_full, dtype=np.int64)
    act_count = np.zeros(s_count, dtype=np.int64)
    for e in range(act_src.shape[0]):
        deg[act_src[e]] += 1
        act_count[act_dst[e]] += 1
    act_ptr = np.zeros(s_count + 1, dtype=np.int64)
    for s in range(s_count):
        act_ptr[s + 1] = act_ptr[s] + act_count[s]
    act_of = np.empty(act_src.shape[0], dtype=np.int64)
    fill = act_ptr[:-1].copy()
    for e in range(act_src.shape[0]):
        s = act_dst[e]
        act_of[fill[s]] = act_src[e]
        fill[s] += 1
    # action node -> its DSG neighbours, CSR by action node
    a_ptr = np.zeros(num_action + 1, dtype=np.int64)
    for e in range(act_src.shape[0]):
        a_ptr[act_src[e] + 1] += 1
    for k in range(num_action):
        a_ptr[k + 1] += a_ptr[k]
    a_nb = np.empty(act_src.shape[0], dtype=np.int64)
    fill_a = a_ptr[:-1].copy()
    for e in range(act_src.shape[0]):
        k = act_src[e]
        a_nb[fill_a[k]] = act_dst[e]
        fill_a[k] += 1
    for s in range(s_count):
        row = sel[s]
        d = act_count[s]
        for p in range(indptr[row], indptr[row + 1]):
            if local[indices[p]] >= 0:
                d += 1
        deg[num_action + s] += d

    # hop distance from the action nodes; all nodes kept when not pruning. An action node's
    # DSG neighbours are 1 hop away and every shortest path from an action node runs through
    # one of them, so a BFS of the observed DSG from them gives the rest.
    hop = np.full(n_full, -1, dtype=np.int64)
    if prune:
        hop[:num_action] = 0
        dist = hop_distances(indptr, indices, act_dst, hops - 1, sel, local)
        for s in range(s_count):
            if dist[s] < hops:
                hop[num_action + s] = dist[s] + 1
    else:
        hop[:] = 0
    new_id = np.full(n_full, -1, dtype=np.int64)
    n_keep = 0
    for u in range(n_full):
        if hop[u] >= 0 and hop[u] <= hops:
            new_id[u] = n_keep
            n_keep += 1
    keep = np.empty(n_keep, dtype=np.int64)
    for u in range(n_full):
        if new_id[u] >= 0:
            keep[new_id[u]] = u
    # edges among kept nodes, grouped by target
    n_edges = 0
    for t in range(n_keep):
        u = keep[t]
        n_edges += 1
        if u < num_action:
            for p in range(a_ptr[u], a_ptr[u + 1]):
                if new_id[num_action + a_nb[p]] >= 0:
                    n_edges += 1
        else:
            s = u - num_action
            for p in range(act_ptr[s], act_ptr[s + 1]):
                if new_id[act_of[p]] >= 0:
                    n_edges += 1
            row = sel[s]
            for p in range(indptr[row], indptr[row + 1]):
                v = local[indices[p]]
                if v >= 0 and new_id[num_action + v] >= 0:
                    n_edges += 1
    edge_index = np.empty((2, n_edges), dtype=np.int64)
    edge_weight = np.empty(n_edges, dtype=np.float32)
    e = 0
    for t in range(n_keep):
        u = keep[t]
        inv_u = 1.0 / np.sqrt(deg[u])
        edge_index[0, e] = t
        edge_index[1, e] = t
        edge_weight[e] = inv_u * inv_u
        e += 1
        if u < num_action:
            for p in range(a_ptr[u], a_ptr[u + 1]):
                v = num_action + a_nb[p]
                if new_id[v] >= 0:
                    edge_index[0, e] = new_id[v]
                    edge_index[1, e] = t
                    edge_weight[e] = inv_u / np.sqrt(deg[v])
                    e += 1
        else:
            s = u - num_action
            for p in range(act_ptr[s], act_ptr[s + 1]):
                v = act_of[p]
                if new_id[v] >= 0:
                    edge_index[0, e] = new_id[v]
                    edge_index[1, e] = t
                    edge_weight[e] = inv_u / np.sqrt(deg[v])
                    e += 1
            row = sel[s]
            for p in range(indptr[row], indptr[row + 1]):
                sv = local[indices[p]]
                if sv >= 0:
                    v = num_action + sv
                    if new_id[v] >= 0:
                        edge_index[0, e] = new_id[v]
                        edge_index[1, e] = t
                        edge_weight[e] = inv_u / np.sqrt(deg[v])
                        e += 1
    return keep, edge_index, edge_weight, deg.sum()


def gcn_coefficients(edge_index: np.ndarray, num_nodes: int) -> np.ndarray:
    """1/sqrt(deg_i deg_j) for an edge list that already holds its self loops (reference
    implementation, used by tests and by graphs built outside the observation builder)."""
    deg = np.bincount(edge_index[1], minlength=num_nodes).astype(np.float64)
    return (1.0 / np.sqrt(deg[edge_index[0]] * deg[edge_index[1]])).astype(np.float32)
