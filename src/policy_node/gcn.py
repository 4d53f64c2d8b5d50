"""Batched sparse GCN over `GraphObservation`s, written for CPU speed.

The observation already carries the GCN coefficients of its full graph
(`edge_weight[e] = 1/sqrt(deg_i deg_j)`, self loops included, see docs/interfaces.md), so
nothing is normalised here: a list of observations becomes one block-diagonal CSR
adjacency whose row i holds the in-edges of node i, and one GCN layer is
`relu(A @ (X W) + b)`, i.e. Kipf & Welling's propagation rule evaluated with
`torch.sparse.mm`. Because the coefficients are those of the full graph, a pruned
observation (only the K-hop field of the action nodes) gives exactly the same action-node
embeddings after K layers as the full one.

Two things make it fast on a CPU beyond that: a receptive-field plan (layer l computes
only the nodes within K - l hops of an action node, so the last layer computes the action
nodes alone), and a backward pass that reuses prebuilt CSR transposes (the full graph's
adjacency is symmetric and is its own) instead of torch's per-call transposition.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch
from numba import njit
from torch import nn

from dsg_node.prune import hop_distances

# CSR tensors are "beta" in torch 2.13 but stable for spmm; one warning per process is noise.
warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta state")


class GraphObservationLike(Protocol):
    """The fields of `dsg_node.observation.GraphObservation` that the policy reads."""

    features: np.ndarray  # float32[N, F] (10 by default), action nodes first
    edge_index: np.ndarray  # int64[2, E], row 0 source j, row 1 target i
    edge_weight: np.ndarray  # float32[E]
    num_action_nodes: int


class LayerAdjacency:
    """The adjacency one GCN layer needs: its output rows over its input's rows.

    `adj` is CSR `[R_out, R_in]`; `adj_t` its transpose, used only by the backward pass
    (both are made on first use: inference never builds a transpose). Without a
    transpose given, `adj` must be square and symmetric, as the contract's coefficients
    of an undirected graph (both directions, self loops) are, and serves as its own.
    """

    def __init__(
        self,
        crow: np.ndarray,
        col: np.ndarray,
        val: np.ndarray,
        shape: tuple[int, int],
        transpose: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self._csr = (crow, col, val)
        self._transpose = transpose
        self.shape = shape
        self.nnz = int(val.shape[0])

    @property
    def csr(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(crow int64[R_out + 1], col int64[nnz], val float32[nnz]): the arrays `adj` wraps."""
        return self._csr

    @functools.cached_property
    def adj(self) -> torch.Tensor:
        return _csr(*self._csr, self.shape)

    @functools.cached_property
    def adj_t(self) -> torch.Tensor:
        if self._transpose is None:
            return self.adj
        return _csr(*self._transpose, (self.shape[1], self.shape[0]))


@dataclass
class GraphBatch:
    """A list of graph observations as one disjoint union graph, ready for the model.

    `action_rows` indexes the action nodes graph by graph (A per graph, in order), so
    `h[action_rows].view(B, A * C)` stacks each graph's action-node embeddings;
    `node_graph` (graph id of each node) and `nodes_per_graph` serve mean pooling when the
    observations have no action layer. `layers`, when present, is the receptive-field
    plan of a K-layer GCN read out at the action nodes: layer l computes only the nodes
    within K - l hops of an action node (the last layer: the action nodes, in
    `action_rows` order), which is exact and skips the rows no readout depends on.
    """

    x: torch.Tensor  # float32[sum N, F]
    full: LayerAdjacency  # the whole block-diagonal graph, [sum N, sum N]
    action_rows: torch.Tensor  # int64[B * A]
    node_graph: torch.Tensor  # int64[sum N]
    nodes_per_graph: torch.Tensor  # int64[B]
    num_graphs: int
    num_action_nodes: int
    layers: tuple[LayerAdjacency, ...] | None = None

    def __len__(self) -> int:
        return self.num_graphs

    @property
    def adj(self) -> torch.Tensor:
        """Sparse CSR float32[sum N, sum N]: row i holds the coefficients of i's in-edges."""
        return self.full.adj


@njit(cache=True)
def csr_by_target(
    src: np.ndarray, dst: np.ndarray, w: np.ndarray, num_nodes: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR (row = target i) of COO edges by a stable counting sort: O(E), no argsort."""
    crow = np.zeros(num_nodes + 1, np.int64)
    for e in range(dst.shape[0]):
        crow[dst[e] + 1] += 1
    for i in range(num_nodes):
        crow[i + 1] += crow[i]
    fill = crow[:-1].copy()
    col = np.empty(src.shape[0], np.int64)
    val = np.empty(src.shape[0], np.float32)
    for e in range(dst.shape[0]):
        k = fill[dst[e]]
        col[k] = src[e]
        val[k] = w[e]
        fill[dst[e]] = k + 1
    return crow, col, val


@njit(cache=True)
def layer_csr(
    crow: np.ndarray,
    col: np.ndarray,
    val: np.ndarray,
    dist: np.ndarray,
    max_row_hops: int,
    max_col_hops: int,
):
    """The sub-adjacency rows {dist <= max_row_hops} x cols {dist <= max_col_hops}, renumbered
    in node order, as CSR plus the CSR of its transpose."""
    n = crow.shape[0] - 1
    row_pos = np.full(n, -1, np.int64)
    col_pos = np.full(n, -1, np.int64)
    n_rows = n_cols = 0
    for i in range(n):
        if dist[i] <= max_row_hops:
            row_pos[i] = n_rows
            n_rows += 1
        if dist[i] <= max_col_hops:
            col_pos[i] = n_cols
            n_cols += 1
    nnz = 0
    for i in range(n):
        if row_pos[i] >= 0:
            nnz += crow[i + 1] - crow[i]
    crow_l = np.zeros(n_rows + 1, np.int64)
    col_l = np.empty(nnz, np.int64)
    val_l = np.empty(nnz, np.float32)
    crow_t = np.zeros(n_cols + 1, np.int64)
    k = 0
    for i in range(n):
        r = row_pos[i]
        if r < 0:
            continue
        for e in range(crow[i], crow[i + 1]):
            c = col_pos[col[e]]  # always kept: an input of a kept row is one hop further
            col_l[k] = c
            val_l[k] = val[e]
            crow_t[c + 1] += 1
            k += 1
        crow_l[r + 1] = k
    for c in range(n_cols):
        crow_t[c + 1] += crow_t[c]
    fill = crow_t[:-1].copy()
    col_t = np.empty(nnz, np.int64)
    val_t = np.empty(nnz, np.float32)
    for r in range(n_rows):
        for e in range(crow_l[r], crow_l[r + 1]):
            t = fill[col_l[e]]
            col_t[t] = r
            val_t[t] = val_l[e]
            fill[col_l[e]] = t + 1
    return crow_l, col_l, val_l, n_rows, crow_t, col_t, val_t, n_cols


def _csr(
    crow: np.ndarray, col: np.ndarray, val: np.ndarray, shape: tuple[int, int]
) -> torch.Tensor:
    return torch.sparse_csr_tensor(
        torch.from_numpy(crow),
        torch.from_numpy(col),
        torch.from_numpy(val),
        size=shape,
        check_invariants=False,
    )


def receptive_field_plan(
    crow: np.ndarray, col: np.ndarray, val: np.ndarray, action_rows: np.ndarray, num_layers: int
) -> tuple[LayerAdjacency, ...]:
    """Per-layer adjacencies of a `num_layers` GCN read out at the action nodes (hops walk
    the in-edges: row i's columns are the nodes that layer reads to compute node i)."""
    dist = hop_distances(crow, col, action_rows, num_layers)
    plan = []
    for layer in range(1, num_layers + 1):
        col_hops = num_layers + 1 if layer == 1 else num_layers - layer + 1
        cl, ccol, cval, nr, ct, tcol, tval, nc = layer_csr(
            crow, col, val, dist, num_layers - layer, col_hops
        )
        plan.append(LayerAdjacency(cl, ccol, cval, (nr, nc), (ct, tcol, tval)))
    return tuple(plan)


def is_symmetric(obs: Any, atol: float = 1e-6) -> bool:
    """Whether an observation's coefficients form a symmetric matrix (each edge both ways,
    equal weights), which the backward pass of `propagate` relies on."""
    n = obs.features.shape[0]
    src, dst = obs.edge_index
    w = np.asarray(obs.edge_weight, np.float64)
    forward = np.argsort(dst * n + src, kind="stable")
    backward = np.argsort(src * n + dst, kind="stable")
    return bool(
        np.array_equal(dst[forward], src[backward])
        and np.array_equal(src[forward], dst[backward])
        and np.allclose(w[forward], w[backward], atol=atol, rtol=0.0)
    )


def batch_graphs(
    obs_list: Sequence[GraphObservationLike], readout_layers: int | None = 3
) -> GraphBatch:
    """Stack observations block-diagonally into one CSR adjacency (rows = targets i).

    The coefficients are taken as given (no normalisation recomputed). NaN feature values
    (NULLs, should a builder emit them) become 0 so that they cannot poison the sums.
    With `readout_layers` = K and an action layer, also plans the K layers' receptive
    fields (`GraphBatch.layers`); None skips that (full-graph layers only).
    """
    if not obs_list:
        raise ValueError("batch_graphs: empty observation list")
    num_action = int(obs_list[0].num_action_nodes)
    sizes = np.fromiter((o.features.shape[0] for o in obs_list), np.int64, len(obs_list))
    if len(obs_list) == 1:
        o = obs_list[0]
        x = np.asarray(o.features, np.float32)
        src, dst = o.edge_index[0], o.edge_index[1]
        w = o.edge_weight
    else:
        if any(int(o.num_action_nodes) != num_action for o in obs_list):
            raise ValueError("batch_graphs: observations mix action-layer sizes")
        offsets = np.zeros(len(obs_list) + 1, np.int64)
        np.cumsum(sizes, out=offsets[1:])
        n_edges = np.fromiter((o.edge_weight.shape[0] for o in obs_list), np.int64, len(obs_list))
        x = np.concatenate([o.features for o in obs_list]).astype(np.float32, copy=False)
        shift = np.repeat(offsets[:-1], n_edges)
        src = np.concatenate([o.edge_index[0] for o in obs_list]) + shift
        dst = np.concatenate([o.edge_index[1] for o in obs_list]) + shift
        w = np.concatenate([o.edge_weight for o in obs_list])
    return _graph_batch(x, src, dst, w, sizes, num_action, readout_layers)


@dataclass
class PackedGraphs:
    """Many observations' arrays concatenated once (`pack_graphs`), so that a subset of
    them collates without a Python pass over its observations (`PackedGraphs.batch`):
    PPO collates every observation of a batch once per epoch, in random minibatches."""

    x: np.ndarray  # float32[sum N, F]
    node_start: np.ndarray  # int64[G + 1]: graph g's nodes are rows node_start[g]:[g + 1]
    src: np.ndarray  # int64[sum E], each graph's own node numbering
    dst: np.ndarray  # int64[sum E]
    w: np.ndarray  # float32[sum E]
    edge_start: np.ndarray  # int64[G + 1]
    num_action_nodes: int
    readout_layers: int | None

    def batch(self, indices: np.ndarray) -> GraphBatch:
        """`batch_graphs` of the observations `indices` (in that order): the same arrays."""
        idx = np.ascontiguousarray(indices, np.int64)
        x, src, dst, w, sizes = gather_graphs(
            self.x, self.node_start, self.src, self.dst, self.w, self.edge_start, idx
        )
        return _graph_batch(x, src, dst, w, sizes, self.num_action_nodes, self.readout_layers)


def pack_graphs(
    obs_list: Sequence[GraphObservationLike], readout_layers: int | None = 3
) -> PackedGraphs:
    """The observations concatenated once, for `PackedGraphs.batch` of any subset."""
    if not obs_list:
        raise ValueError("pack_graphs: empty observation list")
    num_action = int(obs_list[0].num_action_nodes)
    if any(int(o.num_action_nodes) != num_action for o in obs_list):
        raise ValueError("pack_graphs: observations mix action-layer sizes")
    n = len(obs_list)
    node_start = np.zeros(n + 1, np.int64)
    np.cumsum(np.fromiter((o.features.shape[0] for o in obs_list), np.int64, n), out=node_start[1:])
    edge_start = np.zeros(n + 1, np.int64)
    np.cumsum(
        np.fromiter((o.edge_weight.shape[0] for o in obs_list), np.int64, n), out=edge_start[1:]
    )
    return PackedGraphs(
        x=np.concatenate([o.features for o in obs_list]).astype(np.float32, copy=False),
        node_start=node_start,
        src=np.concatenate([o.edge_index[0] for o in obs_list]).astype(np.int64, copy=False),
        dst=np.concatenate([o.edge_index[1] for o in obs_list]).astype(np.int64, copy=False),
        w=np.concatenate([o.edge_weight for o in obs_list]).astype(np.float32, copy=False),
        edge_start=edge_start,
        num_action_nodes=num_action,
        readout_layers=readout_layers,
    )


@njit(cache=True)
def gather_graphs(x, node_start, src, dst, w, edge_start, idx):
    """The graphs `idx` of a pack as one batch's arrays: their feature rows in order, their
    edges in order with node ids shifted to the batch's numbering, and their sizes."""
    n_nodes = n_edges = 0
    for g in idx:
        n_nodes += node_start[g + 1] - node_start[g]
        n_edges += edge_start[g + 1] - edge_start[g]
    out_x = np.empty((n_nodes, x.shape[1]), np.float32)
    out_src = np.empty(n_edges, np.int64)
    out_dst = np.empty(n_edges, np.int64)
    out_w = np.empty(n_edges, np.float32)
    sizes = np.empty(idx.shape[0], np.int64)
    pos = epos = 0
    for j in range(idx.shape[0]):
        g = idx[j]
        a, b = node_start[g], node_start[g + 1]
        out_x[pos : pos + b - a] = x[a:b]
        for k in range(edge_start[g], edge_start[g + 1]):
            out_src[epos] = src[k] + pos
            out_dst[epos] = dst[k] + pos
            out_w[epos] = w[k]
            epos += 1
        sizes[j] = b - a
        pos += b - a
    return out_x, out_src, out_dst, out_w, sizes


def _graph_batch(
    x: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    w: np.ndarray,
    sizes: np.ndarray,
    num_action: int,
    readout_layers: int | None,
) -> GraphBatch:
    """The batch of concatenated graphs (node ids already in the batch's numbering)."""
    offsets = np.zeros(sizes.shape[0] + 1, np.int64)
    np.cumsum(sizes, out=offsets[1:])
    total = int(offsets[-1])
    if np.isnan(x).any():
        x = np.nan_to_num(x, nan=0.0)
    crow, col, val = csr_by_target(
        np.ascontiguousarray(src, np.int64),
        np.ascontiguousarray(dst, np.int64),
        np.ascontiguousarray(w, np.float32),
        total,
    )
    if num_action:
        action_rows = (offsets[:-1, None] + np.arange(num_action)[None, :]).reshape(-1)
    else:
        action_rows = np.zeros(0, np.int64)
    layers = None
    if num_action and readout_layers:
        layers = receptive_field_plan(crow, col, val, action_rows, readout_layers)
    return GraphBatch(
        x=torch.from_numpy(np.ascontiguousarray(x)),
        full=LayerAdjacency(crow, col, val, (total, total)),
        action_rows=torch.from_numpy(action_rows),
        node_graph=torch.from_numpy(np.repeat(np.arange(sizes.shape[0]), sizes)),
        nodes_per_graph=torch.from_numpy(sizes),
        num_graphs=int(sizes.shape[0]),
        num_action_nodes=num_action,
        layers=layers,
    )


class _SparseMatmul(torch.autograd.Function):
    """`adj @ x` whose backward reuses a prebuilt CSR transpose for `adj^T @ grad`.

    torch's own CSR backward transposes the matrix on every call (COO round trip), which
    costs several times the product itself. Gradients flow to `x` only (the coefficients
    are data).
    """

    @staticmethod
    def forward(ctx: Any, a: LayerAdjacency, x: torch.Tensor) -> torch.Tensor:
        ctx.adjacency = a
        return torch.sparse.mm(a.adj, x)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[None, torch.Tensor | None]:
        if not ctx.needs_input_grad[1]:
            return None, None
        return None, torch.sparse.mm(ctx.adjacency.adj_t, grad)


def propagate(a: LayerAdjacency, x: torch.Tensor) -> torch.Tensor:
    """`adj @ x` (sum over in-edges of coefficient * source row), cheap to differentiate."""
    if not x.requires_grad:
        return torch.sparse.mm(a.adj, x)
    return _SparseMatmul.apply(a, x)


class GCNLayer(nn.Module):
    """One Kipf & Welling GCN layer with precomputed coefficients: `A @ X @ W + b`.

    The product is associated whichever way costs fewer multiply-adds: aggregate first
    (`(A X) W`) for the narrow raw features or when `A` has fewer rows than columns (the
    receptive-field plan), transform first (`A (X W)`) otherwise.
    """

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.lin = nn.Linear(in_channels, out_channels, bias=False)
        self.bias = nn.Parameter(torch.zeros(out_channels))

    def forward(self, x: torch.Tensor, a: LayerAdjacency) -> torch.Tensor:
        f_in, f_out = self.lin.in_features, self.lin.out_features
        rows, cols = a.shape
        if a.nnz * f_in + rows * f_in * f_out <= cols * f_in * f_out + a.nnz * f_out:
            return torch.addmm(self.bias, propagate(a, x), self.lin.weight.t())
        return propagate(a, self.lin(x)).add_(self.bias)
