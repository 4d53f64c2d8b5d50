"""The reveal + observation benchmark (`dsgnav bench dsg`), independent of the simulator.

Times `ObservationBuilder.observe` (reveal and graph observation together, one thread)
per step over full episodes along coverage walks of the place graph, after a warm-up that
compiles the numba kernels. The whole set of episodes is repeated: the work of step t is
identical in every repeat (same walks, same seeds, deterministic builder), so the time of
step t is its minimum over the repeats, which removes preemptions by other processes on a
shared machine (they hit random steps); `obs_ms_p50`/`obs_ms_p99` are percentiles of
those per-step times. The raw per-repeat wall-clock p99 (median over repeats) and the
thread CPU time p99 are reported beside them. An untimed builder with pruning off, run
alongside in the first repeat, gives the full observation graph for the node and edge
reduction of the pruned one.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace
from dsg_node.observation import ObservationBuilder, ObservationConfig
from dsgnav.layers import BUILDINGS, ROOMS
from dsgnav_lab.coverage_walk import coverage_walk


def run_observation_bench(
    graph: SceneGraph,
    free_space: EsdfFreeSpace,
    episodes: int = 5,
    steps: int = 400,
    repeats: int = 3,
    config: ObservationConfig | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Per-step timings (ms) and graph sizes over `episodes` coverage-walk episodes."""
    from tqdm import tqdm

    config = config or ObservationConfig()
    full_cfg = dataclasses.replace(config, prune=False)
    warm = ObservationBuilder(config)
    warm.reset(graph, free_space, seed=0)
    for p in coverage_walk(graph, 50, seed=10_000):
        warm.observe(*p)
    walks = [coverage_walk(graph, steps, seed=ep) for ep in range(episodes)]
    keep_layer = graph.layer != BUILDINGS
    sizes: dict[str, list[float]] = {
        k: [] for k in ("acc_n", "acc_e", "full_n", "full_e", "pr_n", "pr_e", "act_e")
    }
    rooms = []
    wall, cpu = [], []
    bar = tqdm(total=repeats * episodes * steps, disable=not progress, desc="bench dsg")
    for rep in range(repeats):
        times, cpu_times = [], []
        for ep, poses in enumerate(walks):
            timed = ObservationBuilder(config)
            timed.reset(graph, free_space, seed=ep)
            full = ObservationBuilder(full_cfg) if rep == 0 else None
            if full is not None:
                full.reset(graph, free_space, seed=ep)
            for x, y, yaw in poses:
                t0, c0 = time.perf_counter(), time.thread_time()
                obs = timed.observe(x, y, yaw)
                times.append(time.perf_counter() - t0)
                cpu_times.append(time.thread_time() - c0)
                bar.update()
                if full is None:
                    continue
                ref = full.observe(x, y, yaw)
                seen = timed.source.observed & keep_layer
                sizes["acc_n"].append(int(seen.sum()))
                sizes["acc_e"].append(
                    int((seen[graph.edges[:, 0]] & seen[graph.edges[:, 1]]).sum())
                )
                sizes["full_n"].append(ref.num_nodes)
                sizes["full_e"].append(ref.edge_index.shape[1])
                sizes["pr_n"].append(obs.num_nodes)
                sizes["pr_e"].append(obs.edge_index.shape[1])
                a = ref.num_action_nodes
                sizes["act_e"].append(
                    int(((ref.edge_index[0] < a) & (ref.edge_index[1] >= a)).sum())
                )
            if rep == 0:
                rooms.append(int((timed.source.observed & (graph.layer == ROOMS)).sum()))
        wall.append(times)
        cpu.append(cpu_times)
    bar.close()
    wall_ms = np.array(wall) * 1e3  # [repeats, episodes * steps]
    step_ms = wall_ms.min(axis=0)
    cpu_ms = np.array(cpu) * 1e3
    s = {k: np.array(v, dtype=float) for k, v in sizes.items()}

    def r(v: float, nd: int = 1) -> float:
        return round(float(v), nd)

    return {
        "obs_ms_p50": r(np.percentile(step_ms, 50), 4),
        "obs_ms_p99": r(np.percentile(step_ms, 99), 4),
        "obs_ms_max": r(step_ms.max(), 4),
        "wall_ms_p99_raw": r(np.median(np.percentile(wall_ms, 99, axis=1)), 4),
        "cpu_ms_p99": r(np.median(np.percentile(cpu_ms, 99, axis=1)), 4),
        "episodes": episodes,
        "steps": steps,
        "repeats": repeats,
        "graph_nodes": graph.num_nodes,
        "graph_edges": graph.num_edges,
        "graph_rooms": int((graph.layer == ROOMS).sum()),
        "acc_nodes_mean": r(s["acc_n"].mean()),
        "acc_edges_mean": r(s["acc_e"].mean()),
        "acc_nodes_final_mean": r(s["acc_n"][steps - 1 :: steps].mean()),
        "rooms_observed_final_mean": r(np.mean(rooms)),
        "obs_nodes_full_mean": r(s["full_n"].mean()),
        "obs_edges_full_mean": r(s["full_e"].mean()),
        "obs_nodes_pruned_mean": r(s["pr_n"].mean()),
        "obs_edges_pruned_mean": r(s["pr_e"].mean()),
        "action_edges_mean": r(s["act_e"].mean(), 2),
        "prune_node_ratio": r((s["pr_n"] / s["full_n"]).mean(), 4),
        "prune_edge_ratio": r((s["pr_e"] / s["full_e"]).mean(), 4),
    }
