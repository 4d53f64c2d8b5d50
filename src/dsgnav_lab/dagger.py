"""DAgger from the frontier planner: a warm start of the GCN by imitation, then PPO.

Behaviour cloning of the privileged sweeper failed (7.4% on office-5..7): it acts on a
floor plan the observation does not hold. The frontier planner (`policy_node.frontier`)
acts only on what the robot observed, so its choices are ones the GCN can learn; and
DAgger (Ross et al., 2011) labels the states the *student* visits, not only the
expert's, so the student learns to recover from its own mistakes. Round r runs
`episodes_per_round` training episodes in which each step's action is the expert's with
probability beta_r = `expert_decay`^r (round 0: the expert drives) and the student's
otherwise; every step is labelled with the expert's action on that state; the student is
then fitted (`dsgnav_lab.offline.behaviour_cloning`, the config's `bc:` section) to
everything gathered so far. PPO then starts from these weights (`TrainConfig.dagger`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dsg_node.observation import ObservationBuilder
from dsgnav_lab.env import ObjectSearchEnv
from dsgnav_lab.offline import assemble_dataset, behaviour_cloning
from dsgnav_lab.scenes import observation_inputs
from policy_node.frames import SensedGraph
from policy_node.frontier import FrontierPolicy
from policy_node.policies import policy_rng, sample_action

DAGGER_SALT = 0xDA66E5
LOG_FIELDS = ("round", "expert_fraction", "steps", "samples", "agreement_before", "accuracy")


@dataclass
class Gathered:
    """Steps gathered by DAgger: per column lists (`offline.assemble_dataset`'s)."""

    cols: dict[str, list] = field(default_factory=lambda: {k: [] for k in _COLS})
    episodes: dict[str, list] = field(
        default_factory=lambda: {k: [] for k in ("len", "scene", "seed", "id", "source")}
    )
    executed: list[int] = field(default_factory=list)
    """the action each step took (the expert's or the student's)"""


_COLS = (
    "features", "node_layer", "node_ids", "edge_index", "edge_weight", "n", "e",
    "num_action_nodes", "pruned", "hops", "step", "action", "reward", "done", "collision",
)  # fmt: skip


def student_action(model: Any, obs: Any, rng: np.random.Generator) -> int:
    """The student's sampled action (the policy's own sampling: `sample_action`)."""
    import torch

    with torch.inference_mode():
        logits = model.logits(model.collate([obs]))[0]
    probs = torch.softmax(logits.double(), -1).numpy()
    return sample_action(probs, rng)


def gather_round(
    env: ObjectSearchEnv,
    model: Any,
    expert_fraction: float,
    episodes: int,
    rng: np.random.Generator,
    out: Gathered,
) -> int:
    """Run `episodes` episodes, each step driven by the expert with probability
    `expert_fraction`, else by the student; label every step with the expert's action
    on it (the student's observation as the sample). Returns the steps run."""
    # the expert sees the student's DSG (its reveal, noise and switches), unpruned as the
    # frontier planner reads it, as `dsgnav eval --policy frontier` with the same overrides
    expert_cfg = replace(env.config.observation, prune=False)
    sensors = FrontierPolicy.sensors
    builder = ObservationBuilder(expert_cfg)
    hops = env.config.observation.hops
    steps = 0
    for _ in range(episodes):
        seed = int(rng.integers(2**31))
        obs, info = env.reset(seed=seed)
        graph, free = observation_inputs(env.scene_name, env.config.sim.generator)
        builder.reset(graph, free, seed)
        expert = FrontierPolicy()
        expert.reset(seed)
        sample_rng, collided, n = policy_rng(seed), False, 0
        while True:
            x, y, yaw = env.sim.pose
            seen = SensedGraph(builder.observe(x, y, yaw), env.sim.render(sensors), (x, y, yaw))
            label = int(expert.act(seen, sample_rng, collided))
            own = student_action(model, obs, sample_rng)
            action = label if rng.random() < expert_fraction else own
            c = out.cols
            c["features"].append(obs.features)
            c["node_layer"].append(obs.node_layer)
            c["node_ids"].append(obs.node_ids)
            c["edge_index"].append(obs.edge_index.T)
            c["edge_weight"].append(obs.edge_weight)
            c["n"].append(obs.num_nodes)
            c["e"].append(obs.edge_index.shape[1])
            c["num_action_nodes"].append(obs.num_action_nodes)
            c["pruned"].append(obs.pruned)
            c["hops"].append(hops if obs.pruned else 0)
            c["step"].append(obs.step)
            c["action"].append(label)
            out.executed.append(action)
            obs, reward, term, trunc, info = env.step(action)
            collided = bool(info["collision"])
            c["reward"].append(float(reward))
            c["done"].append(bool(term or trunc))
            c["collision"].append(collided)
            n += 1
            if term or trunc:
                break
        e = out.episodes
        e["len"].append(n)
        e["scene"].append(env.scene_name)
        e["seed"].append(seed)
        e["id"].append(len(e["id"]))
        e["source"].append("dagger")
        steps += n
    return steps


def dagger_warm_start(
    model: Any, cfg: Any, log_path: Path | None = None, quiet: bool = True
) -> list[dict[str, float]]:
    """Fit `model` (a GraphPolicy) by `cfg.dagger.rounds` rounds of DAgger on the
    training scenes of `cfg` (a TrainConfig); one log row per round (also to
    `log_path`, a CSV)."""
    from dsgnav_lab.offline import action_agreement

    d = cfg.dagger
    env = ObjectSearchEnv(replace(cfg.env, graph_sensors=()))
    env.reset(seed=int(cfg.ppo.seed))  # seeds the env's scene draws once
    rng = np.random.default_rng([int(cfg.ppo.seed), DAGGER_SALT])
    gathered, rows = Gathered(), []
    f = log_path.open("w", newline="") if log_path is not None else None
    writer = csv.DictWriter(f, fieldnames=LOG_FIELDS) if f is not None else None
    if writer is not None:
        writer.writeheader()
    try:
        for r in range(d.rounds):
            beta = math.pow(d.expert_decay, r)
            first = len(gathered.cols["action"])
            steps = gather_round(env, model, beta, d.episodes_per_round, rng, gathered)
            ds = assemble_dataset(gathered.cols, gathered.episodes)
            new = assemble_dataset(
                {k: v[first:] for k, v in gathered.cols.items()},
                {k: v[-d.episodes_per_round :] for k, v in gathered.episodes.items()},
            )
            before = action_agreement(model, new)  # on this round's states, before fitting
            fit = behaviour_cloning(model, ds, cfg.bc, cfg.ppo.gamma, int(cfg.ppo.seed) + r)
            row = {
                "round": r,
                "expert_fraction": beta,
                "steps": steps,
                "samples": len(ds),
                "agreement_before": round(before, 4),
                "accuracy": round(float(fit[-1]["accuracy"]), 4),
            }
            rows.append(row)
            if writer is not None:
                writer.writerow(row)
                f.flush()
            if not quiet:
                print(f"dagger: round {r}: {row}", flush=True)
    finally:
        if f is not None:
            f.close()
    return rows
