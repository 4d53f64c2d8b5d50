"""The GCN policy's forward pass for acting: numba and numpy over the observations' arrays.

A rollout step asks the policy for 8 environments' actions at once, on graphs of ~17
nodes each: torch runs that forward as ~50 small operators, each with a fixed cost that
dwarfs its arithmetic (autograd bookkeeping, dispatch, sparse-tensor construction). Here
the observations' arrays are concatenated once and one numba call (`gcn_readout`) goes
from the edges to the readout: the block-diagonal CSR, the receptive field of the action
nodes, the input encoding and every GCN layer (its aggregation a loop over the CSR, its
dense product one BLAS call); the readout MLP and the heads are BLAS products through
numpy (~8 x 512 x 512 each: what a step of 8 costs now), the sampling one more numba
call (`inverse_cdf`, `log_prob_of`). `GraphPolicy` (policy_node.model) stays the one
definition of the network and what the learner trains; `GcnInference.load` copies its
weights in (the collector does so before every batch). Logits and values equal the torch
module's to float rounding (tests/test_inference.py), on every observation kind the model
reads: pruned or not, with or without the action layer, raw or one-hot classes, scaled or
not.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import torch
from numba import njit

from dsg_node.observation import F_CATEGORY, F_CLASS, F_POSITION
from dsg_node.prune import hop_distances
from policy_node.gcn import GraphBatch, GraphObservationLike, batch_graphs, csr_by_target
from policy_node.model import NODE_CATEGORIES, NUM_NODE_CLASSES, POSITION_SCALE_M, GraphPolicy


@njit(cache=True)
def stack_graphs(edge_index, w, sizes, n_edges):
    """The CSR (rows = targets) of observations' edges concatenated graph by graph, each
    graph's node ids shifted into the batch's numbering: `batch_graphs`' adjacency."""
    num_graphs = sizes.shape[0]
    node_off = np.zeros(num_graphs + 1, np.int64)
    for g in range(num_graphs):
        node_off[g + 1] = node_off[g] + sizes[g]
    src = np.empty(w.shape[0], np.int64)
    dst = np.empty(w.shape[0], np.int64)
    e = 0
    for g in range(num_graphs):
        for _ in range(n_edges[g]):
            src[e] = edge_index[0, e] + node_off[g]
            dst[e] = edge_index[1, e] + node_off[g]
            e += 1
    crow, col, val = csr_by_target(src, dst, w, node_off[num_graphs])
    return crow, col, val, node_off


@njit(cache=True)
def _encoded_row(x, i, keep, keep_div, cls_col, num_classes, cat_col, categories, out):
    """Node i's features as `GraphPolicy.encode` gives them (NaN read as 0, as
    `batch_graphs` does): the kept columns scaled, then the class and category one-hots."""
    out[:] = 0.0
    for j in range(keep.shape[0]):
        v = x[i, keep[j]]
        out[j] = 0.0 if v != v else v / keep_div[j]
    k = keep.shape[0]
    if cls_col >= 0:
        v = x[i, cls_col]
        c = round(v) if v == v else 0  # half to even, as torch.round
        if 0 <= c < num_classes:
            out[k + c] = 1.0
        k += num_classes
    if cat_col >= 0:
        v = x[i, cat_col]
        v = 0.0 if v != v else v
        for q in range(categories.shape[0]):
            if v == categories[q]:
                out[k + q] = 1.0


@njit(cache=True)
def _aggregate(crow, col, val, h, rows):
    """float32[len(rows), width]: row i = the sum over rows[i]'s in-edges of val * h[col],
    in edge order (as torch's CSR product)."""
    width = h.shape[1]
    out = np.zeros((rows.shape[0], width), np.float32)
    for i in range(rows.shape[0]):
        r = rows[i]
        for e in range(crow[r], crow[r + 1]):
            v, c = val[e], col[e]
            for k in range(width):
                out[i, k] += v * h[c, k]
    return out


@njit(cache=True)
def _scatter_relu(res, rows, bias, out):
    """out[rows[i]] = relu(res[i] + bias)."""
    for i in range(rows.shape[0]):
        r = rows[i]
        for k in range(res.shape[1]):
            v = res[i, k] + bias[k]
            out[r, k] = v if v > 0.0 else 0.0


@njit(cache=True)
def gcn_readout(
    x,
    crow,
    col,
    val,
    node_off,
    num_action,
    keep,
    keep_div,
    cls_col,
    num_classes,
    cat_col,
    categories,
    w_first,
    b_first,
    w_rest,
    b_rest,
):
    """The GCN backbone's readout, float32[B, A * C] (action nodes) or [B, C] (mean pool,
    `num_action` 0): `GraphPolicy.readout` in one call, with no per-operator cost.

    Layer l computes only the nodes within L - l hops of an action node (the receptive
    field, exact), every node without an action layer; each layer is associated as
    `GCNLayer.forward` chooses (aggregate first where that is cheaper) and its dense
    product is one BLAS call, so the sums are torch's up to the order of float additions.
    """
    num_graphs = node_off.shape[0] - 1
    n = node_off[num_graphs]
    layers = 1 + w_rest.shape[0]
    f_in, width = w_first.shape
    if num_action > 0:
        sources = np.empty(num_graphs * num_action, np.int64)
        for g in range(num_graphs):
            for a in range(num_action):
                sources[g * num_action + a] = node_off[g] + a
        dist = hop_distances(crow, col, sources, layers)
    else:
        dist = np.zeros(n, np.int64)
    # layer 1: the rows within L - 1 hops, from every node's encoded features
    needed = np.flatnonzero(dist <= layers)
    xe = np.zeros((n, f_in), np.float32)
    for i in needed:
        _encoded_row(x, i, keep, keep_div, cls_col, num_classes, cat_col, categories, xe[i])
    rows = np.flatnonzero(dist <= layers - 1)
    nnz = 0
    for r in rows:
        nnz += crow[r + 1] - crow[r]
    h = np.zeros((n, width), np.float32)
    if nnz * f_in + rows.shape[0] * f_in * width <= n * f_in * width + nnz * width:
        _scatter_relu(np.dot(_aggregate(crow, col, val, xe, rows), w_first), rows, b_first, h)
    else:
        hw = np.zeros((n, width), np.float32)
        res = np.dot(np.ascontiguousarray(xe[needed]), w_first)
        for j in range(needed.shape[0]):
            hw[needed[j]] = res[j]
        _scatter_relu(_aggregate(crow, col, val, hw, rows), rows, b_first, h)
    # layers 2..L: aggregate first (their rows never outnumber their inputs), then BLAS
    for l in range(layers - 1):
        rows = np.flatnonzero(dist <= layers - 2 - l)
        nxt = np.zeros((n, width), np.float32)
        _scatter_relu(np.dot(_aggregate(crow, col, val, h, rows), w_rest[l]), rows, b_rest[l], nxt)
        h = nxt
    if num_action > 0:
        out = np.empty((num_graphs, num_action * width), np.float32)
        for g in range(num_graphs):
            for a in range(num_action):
                out[g, a * width : (a + 1) * width] = h[node_off[g] + a]
        return out
    out = np.zeros((num_graphs, width), np.float32)
    for g in range(num_graphs):
        for i in range(node_off[g], node_off[g + 1]):
            out[g] += h[i]
        out[g] /= np.float32(max(node_off[g + 1] - node_off[g], 1))
    return out


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=x)


@functools.cache
def one_blas_thread() -> None:
    """numpy's BLAS on one thread, for the whole process (once): its products here are
    ~8 x 512 x 512, far too small to split, and a second BLAS thread spin-waiting for a
    core that the other environment or training holds made one forward 30x slower
    (0.9 -> 32 ms per step of 8, measured with a test suite beside it). torch keeps its
    own thread count (`torch_threads`)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")


class GcnInference:
    """`GraphPolicy`'s logits and values with numpy and numba: `decide(obs_list)` from
    the observations (what acting calls: no `GraphBatch`, no torch tensors), `forward(batch)`
    for a collated `GraphBatch`."""

    def __init__(self, model: GraphPolicy) -> None:
        one_blas_thread()
        self.config = cfg = model.config
        self.readout_layers = model.readout_layers
        if cfg.class_encoding == "raw" and cfg.feature_scaling == "none":
            keep = np.arange(cfg.in_features)  # the features as they are
        else:
            drop = ([F_CLASS] if cfg.class_encoding == "onehot" else []) + (
                [F_CATEGORY] if cfg.feature_scaling == "unit" else []
            )
            keep = np.array([k for k in range(cfg.in_features) if k not in drop])
        div = np.ones(cfg.in_features, np.float32)
        if cfg.feature_scaling == "unit":
            div[F_POSITION] = POSITION_SCALE_M
        self._keep, self._keep_div = keep.astype(np.int64), div[keep]
        self._cls_col = F_CLASS if cfg.class_encoding == "onehot" else -1
        self._cat_col = F_CATEGORY if cfg.feature_scaling == "unit" else -1
        self._categories = np.array(NODE_CATEGORIES, np.float32)
        self._action_readout = cfg.readout == "action_nodes"
        self.load(model)

    def load(self, model: GraphPolicy) -> None:
        """Copy `model`'s current weights (after each PPO update: the collector calls it
        before every batch). Each weight is stored transposed, ready for `x @ w`."""
        if model.config != self.config:
            raise ValueError("GcnInference.load: a model of another config")

        def t(linear: torch.nn.Linear) -> np.ndarray:
            return np.ascontiguousarray(linear.weight.detach().numpy().T)

        def b(p: torch.Tensor) -> np.ndarray:
            return p.detach().numpy().copy()

        gcn = [(t(layer.lin), b(layer.bias)) for layer in model.gcn]
        self._w_first, self._b_first = gcn[0]
        c = self._w_first.shape[1]
        self._w_rest = np.stack([w for w, _ in gcn[1:]]) if len(gcn) > 1 else np.zeros((0, c, c))
        self._b_rest = np.stack([b for _, b in gcn[1:]]) if len(gcn) > 1 else np.zeros((0, c))
        self._w_rest = self._w_rest.astype(np.float32, copy=False)
        self._b_rest = self._b_rest.astype(np.float32, copy=False)
        linears = [m for m in model.readout_mlp if isinstance(m, torch.nn.Linear)]
        self._mlp = [(t(m), b(m.bias)) for m in linears]
        self._actor = (t(model.actor), b(model.actor.bias))
        self._critic = (t(model.critic), b(model.critic.bias))

    def collate(self, obs_list: Sequence[GraphObservationLike]) -> GraphBatch:
        """The observations as one batch, with the receptive-field plan where it applies."""
        return batch_graphs(obs_list, readout_layers=self.readout_layers)

    def decide(
        self, obs_list: Sequence[GraphObservationLike], privileged: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Logits float32[B, num_actions] and values float32[B] of the observations: their
        arrays concatenated, then one numba call from the edges to the readout."""
        if not obs_list:
            raise ValueError("decide: empty observation list")
        num_action = int(obs_list[0].num_action_nodes)
        if any(int(o.num_action_nodes) != num_action for o in obs_list):
            raise ValueError("decide: observations mix action-layer sizes")
        if len(obs_list) == 1:
            o = obs_list[0]
            x, edge_index, w = o.features, o.edge_index, o.edge_weight
        else:
            x = np.concatenate([o.features for o in obs_list])
            edge_index = np.concatenate([o.edge_index for o in obs_list], axis=1)
            w = np.concatenate([o.edge_weight for o in obs_list])
        sizes = np.array([o.features.shape[0] for o in obs_list], np.int64)
        n_edges = np.array([o.edge_weight.shape[0] for o in obs_list], np.int64)
        crow, col, val, node_off = stack_graphs(
            np.ascontiguousarray(edge_index, np.int64),
            np.ascontiguousarray(w, np.float32),
            sizes,
            n_edges,
        )
        hidden = self._readout(np.asarray(x, np.float32), crow, col, val, node_off, num_action)
        return self._heads(hidden, privileged)

    def forward(
        self, batch: GraphBatch, privileged: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Logits float32[B, num_actions] and values float32[B] of a collated batch; an
        asymmetric critic (`ModelConfig.critic_privileged`) reads `privileged`
        float32[B, critic_privileged] (None: zeros, as `GraphPolicy.value_head`)."""
        node_off = np.zeros(batch.num_graphs + 1, np.int64)
        np.cumsum(batch.nodes_per_graph.numpy(), out=node_off[1:])
        crow, col, val = batch.full.csr
        hidden = self._readout(batch.x.numpy(), crow, col, val, node_off, batch.num_action_nodes)
        return self._heads(hidden, privileged)

    def _readout(self, x, crow, col, val, node_off, num_action: int) -> np.ndarray:
        """`GraphPolicy.readout` (`gcn_readout`), after the checks the module makes."""
        cfg = self.config
        if self._action_readout and num_action != cfg.num_action_nodes:
            raise ValueError(
                f"model expects {cfg.num_action_nodes} action nodes per "
                f"observation, got {num_action}"
            )
        return gcn_readout(
            x, crow, col, val, node_off, num_action if self._action_readout else 0,
            self._keep, self._keep_div, self._cls_col, NUM_NODE_CLASSES, self._cat_col,
            self._categories, self._w_first, self._b_first, self._w_rest, self._b_rest,
        )  # fmt: skip

    def _heads(
        self, hidden: np.ndarray, privileged: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The readout MLP, the actor's logits and the critic's values (BLAS products)."""
        for w, bias in self._mlp:
            hidden = _relu(hidden @ w + bias)
        logits = hidden @ self._actor[0] + self._actor[1]
        k = self.config.critic_privileged
        critic_in = hidden
        if k:  # the critic's extra columns, in the order torch concatenates them
            if privileged is None:
                privileged = np.zeros((hidden.shape[0], k), np.float32)
            elif privileged.shape != (hidden.shape[0], k):
                raise ValueError(
                    f"forward: privileged inputs of shape {privileged.shape}, "
                    f"expected ({hidden.shape[0]}, {k})"
                )
            critic_in = np.concatenate([hidden, privileged.astype(np.float32)], axis=1)
        values = (critic_in @ self._critic[0] + self._critic[1]).reshape(-1)
        return logits, values


@njit(cache=True)
def inverse_cdf(logits, u):
    """int64[B] draws of the categorical rows `logits[B, A]` for uniforms `u` float64[B]:
    the softmax in float64, its cumulative sum, the count of bins at or below the
    uniform scaled by the last one (`dsgnav_lab.rollout.ActionSampler`'s rule, one call)."""
    rows, width = logits.shape
    out = np.empty(rows, np.int64)
    p = np.empty(width, np.float64)
    for i in range(rows):
        m = np.float64(logits[i, 0])
        for k in range(1, width):
            m = max(m, np.float64(logits[i, k]))
        total = 0.0
        for k in range(width):
            p[k] = np.exp(np.float64(logits[i, k]) - m)
            total += p[k]
        cdf = 0.0
        for k in range(width):
            cdf += p[k] / total
            p[k] = cdf
        scaled, count = u[i] * p[width - 1], 0
        for k in range(width):
            if p[k] <= scaled:
                count += 1
        out[i] = min(count, width - 1)
    return out


@njit(cache=True)
def log_prob_of(logits, actions):
    """float32[B]: log-softmax of each row of float32 `logits` at its action (as
    torch's Categorical normalises: the row's max subtracted, then log-sum-exp)."""
    rows, width = logits.shape
    out = np.empty(rows, np.float32)
    for i in range(rows):
        m = logits[i, 0]
        for k in range(1, width):
            m = max(m, logits[i, k])
        total = np.float32(0.0)
        for k in range(width):
            total += np.exp(logits[i, k] - m)
        out[i] = (logits[i, actions[i]] - m) - np.log(total)
    return out


def softmax(logits: np.ndarray) -> np.ndarray:
    """float32 probabilities of each row's logits (as `torch.softmax` on float32)."""
    z = np.exp(logits - logits.max(axis=1, keepdims=True))
    return z / z.sum(axis=1, keepdims=True)


def fast_forward_for(agent: object) -> GcnInference | None:
    """The numpy forward of `agent` where it has one (the GCN policy), else None (image
    and test agents act through their torch module)."""
    return GcnInference(agent) if isinstance(agent, GraphPolicy) else None
