"""`dsgnav bench train`: training steps/s of each method on this machine.

Each method trains from its committed config (the GCN: configs/dsgnav_gcn.yaml; the
image baselines: configs/baselines/*.yaml) for a few PPO updates in a temporary folder.
The first update is a warm-up (scene building, numba kernels, allocator) and is not
timed; of the rest we report the median per update of the rollout (collecting one batch:
environment steps, rendering, policy forward) and of the learner update (SGD on the
batch), and the end-to-end steps/s they make. The Ray issue adds its distributed
collectors to the same report.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dsgnav.config import replace

METHOD_CONFIGS: dict[str, str] = {
    "gcn": "configs/dsgnav_gcn.yaml",
    "rgb": "configs/baselines/rgb.yaml",
    "rgbd_sem": "configs/baselines/rgbd_sem.yaml",
    "esdf": "configs/baselines/esdf.yaml",
}


def bench_method(config_path: str | Path, updates: int = 3) -> dict[str, Any]:
    """Train `updates` + 1 PPO updates of a config; timings of the last `updates`."""
    import torch

    from dsgnav_lab.env import ObjectSearchVectorEnv
    from dsgnav_lab.ppo import train
    from dsgnav_lab.train_config import build_model, train_config

    cfg = train_config(str(config_path))
    batch = cfg.ppo.batch_size
    cfg = replace(cfg, ppo=replace(cfg.ppo, total_steps=batch * (updates + 1)))
    torch.set_num_threads(max(1, cfg.torch_threads))
    model = build_model(cfg)
    t0 = time.perf_counter()
    envs = ObjectSearchVectorEnv(cfg.ppo.num_envs, cfg.env)
    build_s = time.perf_counter() - t0
    rollout: list[float] = []
    learn: list[float] = []

    def on_update(update: int, stats: dict[str, float], finished: list) -> bool:
        if update > 0:
            rollout.append(stats["time/rollout_s"])
            learn.append(stats["time/update_s"])
        return False

    with tempfile.TemporaryDirectory():
        train(cfg.ppo, envs, model, model.collate, on_update=on_update)
    r, u = statistics.median(rollout), statistics.median(learn)
    return {
        "config": str(config_path),
        "batch_size": batch,
        "num_envs": cfg.ppo.num_envs,
        "torch_threads": cfg.torch_threads,
        "parameters": sum(p.numel() for p in model.parameters()),
        "rollout_steps_per_s": round(batch / r, 1),
        "update_s_per_batch": round(u, 4),
        "train_steps_per_s": round(batch / (r + u), 1),
        "env_build_s": round(build_s, 2),
        "timed_updates": len(rollout),
    }


def run_train_bench(
    methods: list[str], updates: int = 3, progress: Callable[[str], None] = lambda m: None
) -> dict[str, Any]:
    """`bench_method` for each method by name; hours per 10^6 steps alongside."""
    out: dict[str, Any] = {"updates_timed": updates, "methods": {}}
    for name in methods:
        progress(f"{name} ({METHOD_CONFIGS[name]})")
        r = bench_method(METHOD_CONFIGS[name], updates)
        r["hours_per_1e6_steps"] = round(1e6 / r["train_steps_per_s"] / 3600, 2)
        out["methods"][name] = r
    return out
