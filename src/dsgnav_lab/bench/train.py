"""`dsgnav bench train`: training steps/s of each method on this machine.

Each method trains from its committed config (the GCN: configs/dsgnav_gcn.yaml; the
image baselines: configs/baselines/*.yaml) for a few PPO updates in a temporary folder.
The first update is a warm-up (scene building, numba kernels, allocator) and is not
timed; of the rest we report the median per update of the rollout (collecting one batch:
environment steps, rendering, policy forward) and of the learner update (SGD on the
batch), and the end-to-end steps/s they make.

`--ray` adds `ray`: the GCN config (8 environments in all) trained in one invocation
in-process, on Ray with 1 worker of 8 environments and with 2 workers of 4, the same
warm-up and medians (`bench_ray_scaling`); the learner stays in the driver in every mode.
"""

from __future__ import annotations

import json
import os
import pickle
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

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
    policy: list[float] = []

    def on_update(update: int, stats: dict[str, float], finished: list) -> bool:
        if update > 0:
            rollout.append(stats["time/rollout_s"])
            learn.append(stats["time/update_s"])
            if "time/policy_s" in stats:
                policy.append(stats["time/policy_s"])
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
        # choosing the actions of one vector step (collate, forward, sampling), in ms
        "policy_ms_per_vector_step": (
            round(statistics.median(policy) / cfg.ppo.rollout_steps * 1e3, 3) if policy else None
        ),
        "env_build_s": round(build_s, 2),
        "timed_updates": len(rollout),
    }


def run_train_bench(
    methods: list[str],
    updates: int = 3,
    progress: Callable[[str], None] = lambda m: None,
    ray: bool = False,
    ray_address: str | None = None,
    configs: dict[str, str] | None = None,
) -> dict[str, Any]:
    """`bench_method` for each method by name (its config from `configs`, by default
    `METHOD_CONFIGS`); hours per 10^6 steps alongside; with `ray`, `bench_ray_scaling`
    of the GCN config as `ray`."""
    configs = configs or METHOD_CONFIGS
    out: dict[str, Any] = {"updates_timed": updates, "methods": {}}
    if ray:
        out["ray"] = bench_ray_scaling(
            configs["gcn"], updates=updates, address=ray_address, progress=progress
        )
    for name in methods:
        progress(f"{name} ({configs[name]})")
        r = bench_method(configs[name], updates)
        r["hours_per_1e6_steps"] = round(1e6 / r["train_steps_per_s"] / 3600, 2)
        out["methods"][name] = r
    return out


# `bench_method` in a tree of its own (this checkout, or an older commit's worktree), plus
# the policy's ms per vector step measured the same way in both: recorded observations of
# the config's environments through the collector's action choice (`RolloutCollector.act`
# where the tree has it, else the agent's torch forward with the same sampler).
TREE_SCRIPT = """
import json, statistics, sys, time
import numpy as np, torch
from dsgnav_lab.bench.train import bench_method
from dsgnav_lab.env import ObjectSearchVectorEnv
try:
    from dsgnav_lab.rollout import RolloutCollector
except ImportError:  # a tree from before the rollouts left dsgnav_lab.ppo
    from dsgnav_lab.ppo import RolloutCollector
from dsgnav_lab.train_config import build_model, train_config
out = bench_method(sys.argv[1], int(sys.argv[2]))
if len(sys.argv) > 3 and sys.argv[3] == "ray":
    from dsgnav_lab.bench.train import bench_ray_scaling
    out["ray"] = bench_ray_scaling(sys.argv[1], int(sys.argv[2]))
cfg = train_config(sys.argv[1])
if not cfg.env.visual:
    torch.set_num_threads(max(1, cfg.torch_threads))
    model = build_model(cfg).eval()
    envs = ObjectSearchVectorEnv(cfg.ppo.num_envs, cfg.env)
    col = RolloutCollector(envs, model, model.collate, cfg.ppo)
    steps, rng = [], np.random.default_rng(0)
    for _ in range(60):
        steps.append(list(col.next_obs))
        col.next_obs = list(envs.step(rng.integers(0, 3, cfg.ppo.num_envs))[0])
    fast = getattr(col, "fast", None)
    if fast is not None:
        fast.load(model)
    def act(obs):
        if hasattr(col, "act"):
            return col.act(obs)
        with torch.inference_mode():
            return model.get_action_and_value(model.collate(obs), sample=col.sampler)
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        for obs in steps:
            act(obs)
        times.append((time.perf_counter() - t0) / len(steps) * 1e3)
    out["policy_ms_per_vector_step_recorded"] = round(statistics.median(times[1:]), 3)
print("TREE_RESULT " + json.dumps(out))
"""


def bench_in_tree(tree: Path, config: str, updates: int, ray: bool = False) -> dict[str, Any]:
    """`TREE_SCRIPT` run with `tree`'s code (its src/ first on the path), from its root;
    with `ray`, that tree's `bench_ray_scaling` of the config too (as `ray`)."""
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(Path(tree).resolve() / "src")}
    proc = subprocess.run(
        [sys.executable, "-c", TREE_SCRIPT, config, str(updates), *(["ray"] if ray else [])],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("TREE_RESULT ")), None)
    if proc.returncode != 0 or line is None:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"bench train in {tree} failed (exit {proc.returncode}): {tail}")
    return json.loads(line.removeprefix("TREE_RESULT "))


def bench_side_by_side(
    methods: list[str],
    baseline: Path,
    updates: int = 3,
    rounds: int = 2,
    progress: Callable[[str], None] = lambda m: None,
    configs: dict[str, str] | None = None,
    ray: bool = False,
) -> dict[str, Any]:
    """Each method benched by this checkout and by `baseline` (a worktree of an older
    commit) in turns, `rounds` times each, so both trees see the machine of the same
    minutes; medians per tree and the ratios this / baseline (a speed-up > 1). A method's
    config is `configs[method]` (default `METHOD_CONFIGS`), a path relative to each
    tree's root or an absolute one that both trees read. With `ray`, each tree's GCN run
    also runs its `bench_ray_scaling` (in-process vs Ray 1 x 8 vs 2 x 4), so the scaling
    of both trees comes from the same minutes too."""
    configs = configs or METHOD_CONFIGS
    here = Path(__file__).resolve().parents[3]
    trees = {"this": here, "baseline": Path(baseline).resolve()}
    runs: dict[str, dict[str, list[dict[str, Any]]]] = {m: {k: [] for k in trees} for m in methods}
    for rnd in range(rounds):
        for m in methods:
            for name, tree in trees.items():
                progress(f"round {rnd + 1}/{rounds}: {m} in {name} ({tree})")
                r = bench_in_tree(tree, configs[m], updates, ray=ray and m == "gcn")
                if "ray" in r:  # the two ratios the goals name, beside the training numbers
                    r["ray_scaling_2_vs_1"] = r["ray"]["scaling_2_vs_1"]
                    r["ray_1_vs_inprocess"] = r["ray"]["rollout_ratios"]["ray_1_vs_inprocess"]
                runs[m][name].append(r)
    keys = (
        "rollout_steps_per_s",
        "update_s_per_batch",
        "train_steps_per_s",
        "policy_ms_per_vector_step_recorded",
        "ray_scaling_2_vs_1",
        "ray_1_vs_inprocess",
    )
    out: dict[str, Any] = {"updates_timed": updates, "rounds": rounds, "trees": {}}
    out["trees"] = {k: {"path": str(t), "commit": _commit(t)} for k, t in trees.items()}
    out["configs"] = {m: configs[m] for m in methods}
    out["methods"] = {}
    for m in methods:
        med = {
            name: {k: _median([r.get(k) for r in rs]) for k in keys} for name, rs in runs[m].items()
        }
        this, base = med["this"], med["baseline"]
        out["methods"][m] = {
            "this": this,
            "baseline": base,
            "speedup": {
                "rollout": _ratio(this["rollout_steps_per_s"], base["rollout_steps_per_s"]),
                "learner": _ratio(base["update_s_per_batch"], this["update_s_per_batch"]),
                "train": _ratio(this["train_steps_per_s"], base["train_steps_per_s"]),
                "policy": _ratio(
                    base["policy_ms_per_vector_step_recorded"],
                    this["policy_ms_per_vector_step_recorded"],
                ),
            },
            "learner_s_this_over_baseline": _ratio(
                this["update_s_per_batch"], base["update_s_per_batch"]
            ),
            "runs": runs[m],
        }
    out["loadavg_1_5_15_after"] = [round(x, 2) for x in os.getloadavg()]
    return out


def _median(values: list[Any]) -> float | None:
    vals = [v for v in values if v is not None]
    return round(statistics.median(vals), 4) if vals else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return round(a / b, 3) if a and b else None


def _commit(tree: Path) -> str:
    import subprocess

    r = subprocess.run(
        ["git", "-C", str(tree), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True
    )
    return r.stdout.strip() or "unknown"


class _Trainer:
    """One mode of the scaling bench: a network, its optimiser and a collector; `step()`
    is one PPO update (rollout, then learner) and returns the two times."""

    def __init__(self, cfg: Any, make_collector: Any = None) -> None:
        from dsgnav_lab.env import ObjectSearchVectorEnv
        from dsgnav_lab.ppo import make_optimizer, seed_everything
        from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector
        from dsgnav_lab.train_config import build_model

        seed_everything(cfg.ppo.seed)
        self.cfg = cfg
        self.model = build_model(cfg)
        self.optimizer = make_optimizer(self.model, cfg.ppo.learning_rate, cfg.ppo.adam_eps)
        if make_collector is None:
            envs = ObjectSearchVectorEnv(cfg.ppo.num_envs, cfg.env)
            self.collector = RolloutCollector(envs, self.model, self.model.collate, cfg.ppo)
        else:
            self.collector = make_collector(self.model)(cfg.ppo, 0)
        self.buffer = RolloutBuffer(cfg.ppo.rollout_steps, cfg.ppo.num_envs)
        self.rng = np.random.default_rng(cfg.ppo.seed)
        self.rollout: list[float] = []
        self.learn: list[float] = []

    def step(self, timed: bool) -> None:
        from dsgnav_lab.ppo import ppo_update

        self.model.eval()
        t0 = time.perf_counter()
        self.collector.collect(self.buffer)
        t1 = time.perf_counter()
        ppo_update(self.model, self.optimizer, self.buffer, self.cfg.ppo, self.model.collate,
                   self.rng)  # fmt: skip
        t2 = time.perf_counter()
        if timed:
            self.rollout.append(t1 - t0)
            self.learn.append(t2 - t1)

    def result(self) -> dict[str, Any]:
        r, u = statistics.median(self.rollout), statistics.median(self.learn)
        batch = self.cfg.ppo.batch_size
        out = {
            "rollout_s": r,
            "update_s": u,
            "rollout_steps_per_s": round(batch / r, 1),
            "train_steps_per_s": round(batch / (r + u), 1),
            "rollout_s_all": [round(x, 2) for x in self.rollout],
            "update_s_all": [round(x, 2) for x in self.learn],
        }
        if hasattr(self.collector, "weights_bytes"):
            out["weights_bytes_out"] = self.collector.weights_bytes
            out["restarts"] = self.collector.restarts
        return out


def _batch_transfer(cfg: Any) -> dict[str, float]:
    """Bytes of one batch as the workers send it back (pickled buffers; the observations
    dominate) and the seconds to pickle and unpickle it here (what Ray adds per update
    besides the transfer), on one in-process rollout of the config."""
    from dsgnav_lab.env import ObjectSearchVectorEnv
    from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector
    from dsgnav_lab.train_config import build_model

    model = build_model(cfg)
    envs = ObjectSearchVectorEnv(cfg.ppo.num_envs, cfg.env)
    buffer = RolloutBuffer(cfg.ppo.rollout_steps, cfg.ppo.num_envs)
    RolloutCollector(envs, model, model.collate, cfg.ppo).collect(buffer, advantages=False)
    t0 = time.perf_counter()
    data = pickle.dumps(buffer, protocol=pickle.HIGHEST_PROTOCOL)
    t1 = time.perf_counter()
    pickle.loads(data)
    t2 = time.perf_counter()
    return {
        "batch_bytes_back": len(data),
        "batch_pickle_s": round(t1 - t0, 3),
        "batch_unpickle_s": round(t2 - t1, 3),
    }


def bench_ray_scaling(
    config_path: str | Path = METHOD_CONFIGS["gcn"],
    updates: int = 3,
    address: str | None = None,
    progress: Callable[[str], None] = lambda m: None,
) -> dict[str, Any]:
    """In-process vs Ray 1 worker x all environments vs Ray 2 workers x half, in one
    invocation (one embedded Ray, or the cluster at `address`): `updates` timed PPO
    updates of each mode after a warm-up one, the modes taking turns; medians."""
    import torch

    from dsgnav_lab.distributed import RayOptions, ray_session, train_collector
    from dsgnav_lab.train_config import train_config

    cfg = train_config(str(config_path))
    batch, n = cfg.ppo.batch_size, cfg.ppo.num_envs
    torch.set_num_threads(max(1, cfg.torch_threads))
    load = os.getloadavg()
    # the 1-worker and the 2-worker collectors' 3 actors exist at once so that the modes
    # can take turns; one mode runs at a time (at most 2 actors busy), so each asks for
    # half a logical CPU and all fit an embedded ray.init(num_cpus=2)
    with ray_session(RayOptions(workers=2, address=address, num_cpus=2)):
        progress(f"building: in-process ({n} environments), Ray 1 x {n}, Ray 2 x {n // 2}")
        trainers = {"inprocess": _Trainer(cfg)}
        for workers in (1, 2):
            opts = RayOptions(workers=workers, address=address, actor_cpus=0.5)

            def make(model: Any, opts: RayOptions = opts) -> Any:
                return train_collector(cfg, model, opts)

            trainers[f"ray_{workers}"] = _Trainer(cfg, make)
        try:
            # round-robin, so a change of the machine's load hits every mode alike;
            # round 0 is the warm-up (actor start, scene building, numba, allocator)
            for rnd in range(updates + 1):
                for name, t in trainers.items():
                    progress(f"round {rnd}/{updates}: {name}")
                    t.step(timed=rnd > 0)
            modes = {k: t.result() for k, t in trainers.items()}
        finally:
            for t in trainers.values():
                if hasattr(t.collector, "close"):
                    t.collector.close()
    rollout = {k: m["rollout_steps_per_s"] for k, m in modes.items()}
    e2e = {k: m["train_steps_per_s"] for k, m in modes.items()}

    def ratios(d: dict[str, float]) -> dict[str, float]:
        return {
            "ray_1_vs_inprocess": round(d["ray_1"] / d["inprocess"], 3),
            "ray_2_vs_inprocess": round(d["ray_2"] / d["inprocess"], 3),
            "ray_2_vs_ray_1": round(d["ray_2"] / d["ray_1"], 3),
        }

    return {
        "config": str(config_path),
        "batch_size": batch,
        "num_envs": n,
        "timed_updates": updates,
        "order": "round-robin: in-process, ray_1, ray_2 per round; round 0 untimed",
        "rollout_steps_per_s": rollout,
        "rollout_ratios": ratios(rollout),
        "scaling_2_vs_1": round(rollout["ray_2"] / rollout["ray_1"], 3),
        "update_s_per_batch": {k: round(m["update_s"], 3) for k, m in modes.items()},
        "train_steps_per_s": e2e,
        "train_ratios": ratios(e2e),
        "weights_bytes_out": modes["ray_1"]["weights_bytes_out"],
        **_batch_transfer(cfg),
        "restarts": modes["ray_1"]["restarts"] + modes["ray_2"]["restarts"],
        "rollout_s_each": {k: m["rollout_s_all"] for k, m in modes.items()},
        "update_s_each": {k: m["update_s_all"] for k, m in modes.items()},
        "loadavg_1_5_15_before": [round(x, 2) for x in load],
        "loadavg_1_5_15_after": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
    }
