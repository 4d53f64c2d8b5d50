"""The GCN policy's forward pass for acting: numpy and numba over the packed graph arrays.

A rollout step asks the policy for 8 environments' actions at once, on graphs of ~17
nodes each: torch runs that forward as ~50 small operators, each with a fixed cost that
dwarfs its arithmetic (autograd bookkeeping, dispatch, sparse-tensor construction). Here
the same network is evaluated with no autograd and few calls: the sparse aggregation of
each GCN layer in one numba loop over the batch's CSR (`spmm`), every dense product one
BLAS call through numpy. `GraphPolicy` (policy_node.model) stays the one definition of
the network and what the learner trains; `GcnInference.load` copies its weights in (the
collector does so before every batch). Logits and values equal the torch module's to
float rounding (tests/test_inference.py), on every observation kind the model reads:
pruned or not, with or without the action layer, raw or one-hot classes, scaled or not.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import torch
from numba import njit

from dsg_node.observation import F_CATEGORY, F_CLASS, F_POSITION
from policy_node.gcn import GraphBatch, GraphObservationLike, LayerAdjacency, batch_graphs
from policy_node.model import NODE_CATEGORIES, NUM_NODE_CLASSES, POSITION_SCALE_M, GraphPolicy


@njit(cache=True)
def spmm(crow: np.ndarray, col: np.ndarray, val: np.ndarray, x: np.ndarray) -> np.ndarray:
    """`A @ x` for CSR `A` (rows = targets, their in-edges' coefficients) and dense
    float32 `x`, summed in edge order as torch's CSR product does."""
    rows, width = crow.shape[0] - 1, x.shape[1]
    out = np.zeros((rows, width), np.float32)
    for r in range(rows):
        for e in range(crow[r], crow[r + 1]):
            v, c = val[e], col[e]
            for k in range(width):
                out[r, k] += v * x[c, k]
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
    """`GraphPolicy`'s logits and values with numpy: `forward(batch)` for a collated
    `GraphBatch`, `decide(obs_list)` from the observations."""

    def __init__(self, model: GraphPolicy) -> None:
        one_blas_thread()
        self.config = cfg = model.config
        self.readout_layers = model.readout_layers
        drop = ([F_CLASS] if cfg.class_encoding == "onehot" else []) + (
            [F_CATEGORY] if cfg.feature_scaling == "unit" else []
        )
        self._keep = np.array([k for k in range(cfg.in_features) if k not in drop])
        div = np.ones(cfg.in_features, np.float32)
        if cfg.feature_scaling == "unit":
            div[F_POSITION] = POSITION_SCALE_M
        self._keep_div = div[self._keep]
        self._class_ids = np.arange(NUM_NODE_CLASSES, dtype=np.float32)
        self._categories = np.array(NODE_CATEGORIES, np.float32)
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

        self._gcn = [(t(layer.lin), b(layer.bias)) for layer in model.gcn]
        linears = [m for m in model.readout_mlp if isinstance(m, torch.nn.Linear)]
        self._mlp = [(t(m), b(m.bias)) for m in linears]
        self._actor = (t(model.actor), b(model.actor.bias))
        self._critic = (t(model.critic), b(model.critic.bias))

    def collate(self, obs_list: Sequence[GraphObservationLike]) -> GraphBatch:
        """The observations as one batch, with the receptive-field plan where it applies."""
        return batch_graphs(obs_list, readout_layers=self.readout_layers)

    def decide(self, obs_list: Sequence[GraphObservationLike]) -> tuple[np.ndarray, np.ndarray]:
        """Logits float32[B, num_actions] and values float32[B] of the observations."""
        return self.forward(self.collate(obs_list))

    def forward(
        self, batch: GraphBatch, privileged: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Logits float32[B, num_actions] and values float32[B] of a collated batch; an
        asymmetric critic (`ModelConfig.critic_privileged`) reads `privileged`
        float32[B, critic_privileged] (None: zeros, as `GraphPolicy.value_head`)."""
        hidden = self._readout(batch)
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

    # ---- the backbone, as GraphPolicy.readout computes it --------------------------------

    def _encode(self, x: np.ndarray) -> np.ndarray:
        cfg = self.config
        if cfg.class_encoding == "raw" and cfg.feature_scaling == "none":
            return x
        parts = [x[:, self._keep] / self._keep_div]
        if cfg.class_encoding == "onehot":
            cls = np.round(x[:, F_CLASS : F_CLASS + 1])
            parts.append((cls == self._class_ids).astype(np.float32))
        if cfg.feature_scaling == "unit":
            cat = x[:, F_CATEGORY : F_CATEGORY + 1]
            parts.append((cat == self._categories).astype(np.float32))
        return np.concatenate(parts, axis=1)

    def _layer(self, h: np.ndarray, a: LayerAdjacency, w: np.ndarray, bias: np.ndarray):
        """One GCN layer + ReLU, associated as `GCNLayer.forward` chooses (the same sums)."""
        f_in, f_out = w.shape
        rows, cols = a.shape
        crow, col, val = a.csr
        if a.nnz * f_in + rows * f_in * f_out <= cols * f_in * f_out + a.nnz * f_out:
            out = spmm(crow, col, val, h) @ w + bias
        else:
            out = spmm(crow, col, val, h @ w) + bias
        return _relu(out)

    def _readout(self, batch: GraphBatch) -> np.ndarray:
        cfg = self.config
        h = self._encode(batch.x.numpy())
        if cfg.readout == "action_nodes":
            if batch.num_action_nodes != cfg.num_action_nodes:
                raise ValueError(
                    f"model expects {cfg.num_action_nodes} action nodes per "
                    f"observation, got {batch.num_action_nodes}"
                )
            plan = batch.layers
            if plan is not None and len(plan) == len(self._gcn):
                for (w, bias), a in zip(self._gcn, plan, strict=True):
                    h = self._layer(h, a, w, bias)
            else:
                for w, bias in self._gcn:
                    h = self._layer(h, batch.full, w, bias)
                h = h[batch.action_rows.numpy()]
            return h.reshape(batch.num_graphs, -1)
        for w, bias in self._gcn:
            h = self._layer(h, batch.full, w, bias)
        sums = np.zeros((batch.num_graphs, h.shape[1]), np.float32)
        np.add.at(sums, batch.node_graph.numpy(), h)
        counts = np.maximum(batch.nodes_per_graph.numpy(), 1).astype(np.float32)
        return sums / counts[:, None]


def log_softmax(logits: np.ndarray) -> np.ndarray:
    """float32 log-probabilities of each row's logits (as torch's Categorical normalises)."""
    m = logits.max(axis=1, keepdims=True)
    z = logits - m
    return z - np.log(np.exp(z).sum(axis=1, keepdims=True))


def softmax(logits: np.ndarray) -> np.ndarray:
    """float32 probabilities of each row's logits (as `torch.softmax` on float32)."""
    z = np.exp(logits - logits.max(axis=1, keepdims=True))
    return z / z.sum(axis=1, keepdims=True)


def fast_forward_for(agent: object) -> GcnInference | None:
    """The numpy forward of `agent` where it has one (the GCN policy), else None (image
    and test agents act through their torch module)."""
    return GcnInference(agent) if isinstance(agent, GraphPolicy) else None
