"""`dsgnav bench policy`: our sparse GCN policy against torch_geometric's GCNConv.

Three numbers, on a batch of graph observations (real office-6 ones when the simulator
and the observation builder are importable, synthetic ones otherwise):

- `speedup_vs_pyg`: one training step's forward + backward as training runs it (pruned
  observations -> `batch_graphs` -> our model) against the same network built from PyG's
  `GCNConv` with its defaults (self loops and normalisation recomputed every call) on the
  unpruned observations (`Batch.from_data_list` -> model), after checking that both give
  the same action-node embeddings to 1e-5 with the same weights;
- `kernel_speedup_vs_pyg`: the 3 GCN layers alone over all nodes, forward + backward,
  on identical (unpruned, pre-batched) graphs;
- `infer_ms_p50`: one pruned observation -> action logits with the policy's numpy forward
  (`policy_node.inference`, what the policy node pays per step), one thread; beside it
  `infer_ms_p50_torch`, the torch module's forward under `torch.inference_mode`.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from policy_node.gcn import batch_graphs, is_symmetric
from policy_node.inference import GcnInference
from policy_node.model import GraphPolicy, ModelConfig, actor_critic_heads

GOAL_INFER_MS = 0.5
GOAL_SPEEDUP = 4.0
ATOL = 1e-5


def office_observations(
    count: int,
    scene: str = "office-6",
    seed: int = 0,
) -> tuple[list[Any], list[Any]]:
    """(full, pruned) observations of the same steps of bump-policy episodes in `scene`.

    Two builders see the same poses, one with `prune=False`; observations are sampled
    over whole 400-step episodes so that early (small) and late (large) graphs both occur.
    """
    from dsg_node.observation import ObservationBuilder, ObservationConfig
    from dsgnav_lab.scenes import observation_inputs
    from policy_node.baselines import BumpPolicy
    from sim_node.sim import OfficeSim, SimConfig

    sim = OfficeSim(SimConfig())
    graph, free = observation_inputs(scene, sim.config.generator)
    builders = (
        ObservationBuilder(ObservationConfig(prune=False)),
        ObservationBuilder(ObservationConfig(prune=True)),
    )
    rng = np.random.default_rng(seed)
    policy = BumpPolicy()
    full: list[Any] = []
    pruned: list[Any] = []
    episode = 0
    while len(full) < count:
        ep_seed = seed + episode
        start = sim.reset(scene, ep_seed)
        policy.reset(ep_seed)
        for b in builders:
            b.reset(graph, free, ep_seed)
        pose, collided = (start.x, start.y, start.yaw), False
        for _ in range(sim.config.max_steps):
            if rng.random() < 0.08:
                full.append(builders[0].observe(*pose))
                pruned.append(builders[1].observe(*pose))
                if len(full) >= count:
                    break
            else:
                for b in builders:
                    b.observe(*pose)
            step = sim.step(policy.act(None, rng, collided))
            pose, collided = step.pose, step.collision
            if step.done:
                break
        episode += 1
    return full, pruned


def prune(obs: Any, hops: int) -> Any:
    """K-hop pruning of a synthetic observation (real ones come pruned from dsg_node)."""
    from dsgnav_lab.synthetic import prune_k_hop

    return prune_k_hop(obs, hops)


def load_observations(
    count: int, source: str, seed: int, hops: int
) -> tuple[list[Any], list[Any], str, str | None]:
    """(full, pruned, source used, note); falls back to synthetic when office-6 is absent."""
    from dsgnav_lab.synthetic import synthetic_observations

    if source in ("auto", "office-6"):
        try:
            full, pruned = office_observations(count, "office-6", seed)
            return full, pruned, "office-6", None
        except Exception as e:  # noqa: BLE001  (any failure of a package still landing)
            if source == "office-6":
                raise
            note = f"office-6 observations unavailable ({type(e).__name__}: {e}); synthetic"
    else:
        note = None
    full = synthetic_observations(count, seed)
    return full, [prune(o, hops) for o in full], "synthetic", note


class PygPolicy(nn.Module):
    """The same network with torch_geometric GCNConv layers (defaults), weights copied."""

    def __init__(self, ours: GraphPolicy) -> None:
        super().__init__()
        from torch_geometric.nn import GCNConv

        cfg = ours.config
        widths = [cfg.in_features] + [cfg.gcn_channels] * cfg.gcn_layers
        pairs = zip(widths[:-1], widths[1:], strict=True)
        self.convs = nn.ModuleList(GCNConv(a, b) for a, b in pairs)
        with torch.no_grad():
            for conv, layer in zip(self.convs, ours.gcn, strict=True):
                conv.lin.weight.copy_(layer.lin.weight)
                conv.bias.copy_(layer.bias)
        self.readout_mlp = copy.deepcopy(ours.readout_mlp)
        self.actor = copy.deepcopy(ours.actor)
        self.critic = copy.deepcopy(ours.critic)
        self.num_action_nodes = cfg.num_action_nodes

    def node_embeddings(self, data: Any) -> torch.Tensor:
        h = data.x
        for conv in self.convs:
            h = torch.relu(conv(h, data.edge_index))
        return h

    def action_rows(self, data: Any) -> torch.Tensor:
        return (data.ptr[:-1, None] + torch.arange(self.num_action_nodes)).reshape(-1)

    def hidden(self, data: Any) -> torch.Tensor:
        h = self.node_embeddings(data)
        return self.readout_mlp(h[self.action_rows(data)].reshape(data.num_graphs, -1))

    def forward(self, data: Any) -> tuple[torch.Tensor, torch.Tensor]:
        hidden = self.hidden(data)
        return self.actor(hidden), self.critic(hidden)


def to_pyg(obs_list: list[Any]) -> list[Any]:
    """PyG `Data` objects of the observations (features with NULLs zeroed, as we do)."""
    from torch_geometric.data import Data

    return [
        Data(
            x=torch.from_numpy(np.nan_to_num(o.features, nan=0.0)),
            edge_index=torch.from_numpy(o.edge_index),
            num_nodes=o.features.shape[0],
        )
        for o in obs_list
    ]


def median_ms(fns: list[Callable[[], Any]], repeats: int, warmup: int = 3) -> list[float]:
    """Median wall time (ms) of each function, timed in alternation so that the load of
    the shared cores hits all of them alike (medians resist the rest of the noise)."""
    for _ in range(warmup):
        for fn in fns:
            fn()
    times = np.empty((repeats, len(fns)))
    for r in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            times[r, k] = time.perf_counter() - t0
    return [1e3 * float(v) for v in np.median(times, axis=0)]


def run_policy_bench(
    batch: int = 128,
    repeats: int = 20,
    infer_calls: int = 2000,
    threads: int = 1,
    source: str = "auto",
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """All measurements of `dsgnav bench policy` as one dict."""
    threads_before = torch.get_num_threads()
    try:
        return _run_policy_bench(batch, repeats, infer_calls, threads, source, seed, progress)
    finally:
        torch.set_num_threads(threads_before)


def _run_policy_bench(
    batch: int,
    repeats: int,
    infer_calls: int,
    threads: int,
    source: str,
    seed: int,
    progress: Callable[[str], None] | None,
) -> dict[str, Any]:
    from torch_geometric.data import Batch

    say = progress or (lambda _msg: None)
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    say("loading observations")
    cfg = ModelConfig()
    full, pruned, used, note = load_observations(batch, source, seed, cfg.gcn_layers)
    ours = GraphPolicy(cfg)
    pyg = PygPolicy(ours)
    data_full = to_pyg(full)

    symmetric = all(is_symmetric(o) for o in full + pruned)
    if not symmetric:
        raise RuntimeError("observation coefficients are not symmetric (docs/interfaces.md)")
    say("checking outputs against PyG")
    with torch.no_grad():
        b = ours.collate(pruned)
        h_ours = ours.action_embeddings(b)
        pb = Batch.from_data_list(data_full)
        h_pyg = pyg.node_embeddings(pb)[pyg.action_rows(pb)]
        max_diff = float((h_ours - h_pyg).abs().max())
        logits_diff = float((ours.logits(b) - pyg(pb)[0]).abs().max())
    if not max_diff <= ATOL:
        raise RuntimeError(f"action-node embeddings differ from PyG by {max_diff:.2e} > {ATOL}")

    def train_step_ours() -> None:
        bb = ours.collate(pruned)
        _, logp, ent, value = ours.get_action_and_value(bb, torch.zeros(batch, dtype=torch.long))
        (logp.sum() + ent.sum() + value.sum()).backward()

    def train_step_pyg() -> None:
        pbb = Batch.from_data_list(data_full)
        _, logp, ent, value = actor_critic_heads(
            pyg.actor, pyg.critic, pyg.hidden(pbb), torch.zeros(batch, dtype=torch.long)
        )
        (logp.sum() + ent.sum() + value.sum()).backward()

    say("timing training steps")
    ours_ms, pyg_ms = median_ms([train_step_ours, train_step_pyg], repeats)

    # kernel only: the 3 GCN layers over every node of identical unpruned graphs (no
    # receptive-field plan), batching done beforehand, gradients for the weights
    bf = batch_graphs(full, readout_layers=None)
    pf = Batch.from_data_list(data_full)

    def kernel_ours() -> None:
        ours.node_embeddings(bf).sum().backward()

    def kernel_pyg() -> None:
        pyg.node_embeddings(pf).sum().backward()

    say("timing kernels")
    k_ours_ms, k_pyg_ms = median_ms([kernel_ours, kernel_pyg], repeats)

    say("timing single-observation inference")
    torch.set_num_threads(1)
    fast = GcnInference(ours)

    def infer_fast(o: Any) -> None:
        fast.decide([o])

    def infer_torch(o: Any) -> None:
        ours.logits(ours.collate([o]))

    times, times_torch = np.empty(infer_calls), np.empty(infer_calls)
    with torch.inference_mode():
        for i in range(20):
            infer_fast(pruned[i % batch])
            infer_torch(pruned[i % batch])
        for i in range(infer_calls):  # the two in turns: the same minutes of the machine
            for f, out in ((infer_fast, times), (infer_torch, times_torch)):
                t0 = time.perf_counter()
                f(pruned[i % batch])
                out[i] = time.perf_counter() - t0
    torch.set_num_threads(threads)
    infer_p50 = 1e3 * float(np.median(times))

    def mean_size(obs: list[Any], attr: str) -> float:
        return float(
            np.mean([getattr(o, attr).shape[-1 if attr == "edge_weight" else 0] for o in obs])
        )

    result: dict[str, Any] = {
        "bench": "policy",
        "source": used,
        "batch": batch,
        "threads": threads,
        "nodes_mean_full": mean_size(full, "features"),
        "nodes_mean_pruned": mean_size(pruned, "features"),
        "edges_mean_full": mean_size(full, "edge_weight"),
        "edges_mean_pruned": mean_size(pruned, "edge_weight"),
        "symmetric": symmetric,
        "max_abs_diff_action_nodes": max_diff,
        "max_abs_diff_logits": logits_diff,
        "train_step_ms_ours": ours_ms,
        "train_step_ms_pyg": pyg_ms,
        "speedup_vs_pyg": pyg_ms / ours_ms,
        "kernel_ms_ours": k_ours_ms,
        "kernel_ms_pyg": k_pyg_ms,
        "kernel_speedup_vs_pyg": k_pyg_ms / k_ours_ms,
        "infer_ms_p50": infer_p50,
        "infer_ms_p90": 1e3 * float(np.quantile(times, 0.9)),
        "infer_ms_p50_torch": 1e3 * float(np.median(times_torch)),
    }
    result["goals_met"] = bool(
        result["infer_ms_p50"] <= GOAL_INFER_MS and result["speedup_vs_pyg"] >= GOAL_SPEEDUP
    )
    if note:
        result["note"] = note
    return result
