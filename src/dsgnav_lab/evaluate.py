"""Evaluation: fixed per-episode seeds, episodes run with any policy, the paper's statistics.

The per-episode records (`EpisodeRecord`) and the report (`evaluation_report`,
`report_markdown`) are shared by both drivers: `evaluate` (`dsgnav eval`, the evaluations
of `dsgnav experiment`) fills them in-process here, `dsgnav run` fills them from the node
graph's `episode/status` messages. The statistics
are `dsgnav_lab.stats` (mean and 95% bootstrap CI).

Episode `i` of an evaluation with base seed `S` has seed `episode_seed(S, i)`; that seed
fixes the start pose, the targets, the observation noise and the policy's action
sampling (`policy_rng(seed)`), so any driver replays the same episode.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dsgnav_lab import stats
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv
from policy_node.baselines import Policy
from policy_node.policies import policy_rng
from policy_node.spec import PolicySpec, is_privileged, policy_tag
from sim_node.metrics import EpisodeMetrics

SEEDS_PER_BASE = 100_000


def episode_seed(base_seed: int, index: int) -> int:
    """Seed of episode `index` of an evaluation with base seed `base_seed`."""
    return int(base_seed) * SEEDS_PER_BASE + int(index)


@dataclass
class EpisodeRecord:
    """One finished episode: where, which seed, what the policy did, its measures (the
    paper's and the difficulty diagnostics)."""

    scene: str
    seed: int
    actions: list[int] = field(default_factory=list)
    metrics: dict[str, float] = field(default_factory=dict)

    @staticmethod
    def measures(m: EpisodeMetrics) -> dict[str, float]:
        """An episode's metrics under the statistics' names (dsgnav_lab.stats.METRICS,
        then DIAGNOSTICS), plus raw counts and the target floor's area for the JSON."""
        return {
            "targets_found_pct": m.targets_found_pct,
            "collisions": float(m.collisions),
            "area_explored": float(m.area_explored_m2),
            "path_length": float(m.path_length_m),
            "targets_found": float(m.targets_found),
            "steps": float(m.steps),
            "target_floor_covered_pct": m.target_floor_covered_pct,
            "target_room_steps_pct": m.target_room_steps_pct,
            "turn_steps_pct": m.turn_steps_pct,
            "targets_per_cell": m.targets_per_cell,
            "collisions_slide": float(m.collisions_slide),
            "collisions_blocked": float(m.collisions_blocked),
            "target_floor": float(m.target_floor_m2),
            "target_floor_covered": float(m.target_floor_covered_m2),
        }


def run_episodes(
    make: Callable[[], Policy],
    scene: str,
    seeds: Sequence[int],
    env_config: EnvConfig,
    num_envs: int = 1,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
) -> list[EpisodeRecord]:
    """Run one episode per seed on `scene`, `num_envs` at a time; records in seed order.

    A policy with `act_batch` (the GNN) is asked once per step for all running episodes;
    an image policy keeps a GRU state per episode, so each slot gets a `sibling` over the
    same network and `act_group` decides for them in one forward pass; scripted policies
    keep per-episode state, so each slot gets its own from `make()`.
    """
    num_envs = max(1, min(num_envs, len(seeds)))
    first = make()
    batched = hasattr(first, "act_batch")
    grouped = hasattr(first, "act_group")
    if batched:
        policies = [first] * num_envs
    elif grouped:
        policies = [first] + [first.sibling() for _ in range(num_envs - 1)]
    else:
        policies = [first] + [make() for _ in range(num_envs - 1)]
    envs = [ObjectSearchEnv(env_config) for _ in range(num_envs)]
    records: dict[int, EpisodeRecord] = {}
    slots: list[dict[str, Any] | None] = [None] * num_envs
    queue = list(enumerate(seeds))

    def start(i: int) -> None:
        if not queue:
            slots[i] = None
            return
        k, seed = queue.pop(0)
        obs, _ = envs[i].reset(seed=int(seed), options={"scene": scene})
        policies[i].reset(int(seed))
        if getattr(policies[i], "privileged", False):  # reference agents read the ground truth
            policies[i].attach(envs[i].sim)
        slots[i] = {
            "k": k,
            "obs": obs,
            "rng": policy_rng(seed),
            "collided": False,
            "rec": EpisodeRecord(scene, int(seed)),
        }

    for i in range(num_envs):
        start(i)
    while any(s is not None for s in slots):
        active = [i for i, s in enumerate(slots) if s is not None]
        if batched:
            acts = first.act_batch(
                [slots[i]["obs"] for i in active],
                [slots[i]["rng"] for i in active],
                [slots[i]["collided"] for i in active],
            )
        elif grouped:
            acts = first.act_group(
                [policies[i] for i in active],
                [slots[i]["obs"] for i in active],
                [slots[i]["rng"] for i in active],
            )
        else:
            acts = [
                policies[i].act(slots[i]["obs"], slots[i]["rng"], slots[i]["collided"])
                for i in active
            ]
        for i, a in zip(active, acts, strict=True):
            s = slots[i]
            obs, _, term, trunc, info = envs[i].step(int(a))
            s["rec"].actions.append(int(a))
            s["obs"], s["collided"] = obs, bool(info["collision"])
            if term or trunc:
                s["rec"].metrics = EpisodeRecord.measures(info["episode_metrics"])
                records[s["k"]] = s["rec"]
                if on_episode is not None:
                    on_episode(s["rec"])
                start(i)
    return [records[k] for k in sorted(records)]


def evaluation_report(
    policy: str, records: Sequence[EpisodeRecord], settings: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The JSON report of either driver (what `--json` writes): per scene and overall
    mean + 95% CI of the paper's measures and the diagnostics, the settings with the
    digest of every episode's actions (`actions_digest`), every episode."""
    keys = (*stats.METRICS, *stats.DIAGNOSTICS)
    by_scene: dict[str, list[dict[str, float]]] = {}
    for r in records:
        by_scene.setdefault(r.scene, []).append(r.metrics)
    return {
        "policy": policy,
        "privileged": is_privileged(policy),
        "settings": {**(settings or {}), "actions_digest": actions_digest(records)},
        "overall": stats.summarize([r.metrics for r in records], keys),
        "scenes": {s: stats.summarize(ms, keys) for s, ms in by_scene.items()},
        "episodes": [asdict(r) for r in records],
    }


def report_markdown(report: dict[str, Any], metrics: Sequence[str] = tuple(stats.METRICS)) -> str:
    """A table of a report, one row per scene and one for all of them: the paper's
    measures, or `metrics` (e.g. `stats.DIAGNOSTICS`)."""
    name = report["policy"]
    tag = "privileged" if report.get("privileged") else policy_tag(name)
    if tag:  # privileged: reads the simulator's ground truth, never a robot's result
        name = f"{name} ({tag})"
    rows = {f"{name} {s}": v for s, v in report["scenes"].items()}
    rows[f"{name} (all, n={report['overall']['episodes']})"] = report["overall"]
    return stats.markdown_table(rows, tuple(metrics))


def actions_digest(records: Sequence[EpisodeRecord]) -> str:
    """A short hash of every episode's actions, for comparing drivers at a glance."""
    import hashlib

    h = hashlib.sha256()
    for r in records:
        h.update(f"{r.scene}:{r.seed}:".encode())
        h.update(np.asarray(r.actions, np.uint8).tobytes())
    return h.hexdigest()[:16]


def generator_note(trained_on: int | None, generator: int) -> str | None:
    """A note when a checkpoint meets offices of another generator version than its own."""
    if trained_on is None or trained_on == generator:
        return None
    return (
        f"note: the policy was trained on generator version {trained_on}, "
        f"evaluated on version {generator}"
    )


def evaluate(
    policy: PolicySpec,
    scenes: Sequence[str],
    episodes: int = 50,
    seed: int = 0,
    generator: int | None = None,
    num_envs: int = 8,
    greedy: bool = False,
    overrides: dict[str, Any] | None = None,
    quiet: bool = False,
    done: dict[str, list[EpisodeRecord]] | None = None,
    on_scene: Callable[[str, list[EpisodeRecord]], None] | None = None,
) -> dict[str, Any]:
    """`episodes` episodes per scene of `policy`, in-process: the report `dsgnav eval
    --json` writes (`evaluation_report`).

    `done` holds the episode records of scenes already evaluated (they are not run
    again; every episode depends only on its scene and seed, so the report is the same);
    `on_scene(scene, records)` is called as each scene finishes (`dsgnav experiment`
    keeps them, so an interrupted evaluation resumes scene by scene). `generator` None
    means the current version. Raises `ObservationMismatch` (overrides the policy cannot
    take) and ValueError (an unknown generator) before any episode runs."""
    from tqdm import tqdm

    from dsgnav.config import replace
    from dsgnav_lab.agents import build_policy
    from sim_node.layout import GENERATOR_VERSION
    from sim_node.scene import check_generator

    generator = check_generator(GENERATOR_VERSION if generator is None else generator)
    overrides = dict(overrides or {})
    done = dict(done or {})
    make, obs = build_policy(policy, greedy, overrides)
    note = generator_note(policy.generator, generator)
    if note:
        print(note, file=sys.stderr)
    base = EnvConfig()
    env_cfg = EnvConfig(
        scenes=tuple(scenes),
        sim=replace(base.sim, generator=generator),
        observation=obs,
        visual=policy.visual,  # an image baseline sees rendered images, no graph
        graph_sensors=policy.graph_sensors,  # the frontier planner's local ESDF
    )
    seeds = [episode_seed(seed, i) for i in range(episodes)]
    records = []
    bar = tqdm(
        total=len(scenes) * len(seeds),
        initial=sum(len(done[s]) for s in scenes if s in done),
        unit="ep",
        desc="eval",
        disable=quiet,
        file=sys.stderr,
    )
    for scene in scenes:
        if scene in done:
            records += done[scene]
            continue
        part = run_episodes(
            make, scene, seeds, env_cfg, num_envs, on_episode=lambda r: bar.update(1)
        )
        if on_scene is not None:
            on_scene(scene, part)
        records += part
    bar.close()
    settings = {
        "scenes": list(scenes),
        "episodes": episodes,
        "seed": seed,
        "generator": generator,
        "num_envs": num_envs,
        "greedy": greedy,
        "observation_overrides": overrides,
    }
    if policy.generator is not None:
        settings["trained_on_generator"] = policy.generator
    return evaluation_report(policy.text, records, settings)
