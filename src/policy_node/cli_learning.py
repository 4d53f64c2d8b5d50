"""Commands `dsgnav train`, `dsgnav eval` and `dsgnav plot curve`.

Handlers import torch and the simulator lazily, so `dsgnav --help` stays fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dsgnav.cli import CliError

# Observation switches settable on `dsgnav eval` / `dsgnav run` (the paper's studies).
OBS_FLAGS = {
    "no_hierarchy": "places only: no objects or rooms (No Hierarchy)",
    "no_memory": "only what is visible now, no visited flag (No Memory)",
    "no_occlusion_check": "action-layer edges without free-space checks (No Occ. Check)",
    "no_action_layer": "no action nodes (No Action Layer; needs a mean_pool policy)",
}
OBS_VALUES = {
    "position_noise_sd": "per-node position noise SD, m (noise study: 0.5 .. 2)",
    "label_corruption": "fraction of object/room labels corrupted (0 .. 1)",
    "delayed_rooms": "a room appears once this fraction of its places was seen (paper: 0.5)",
    "reveal_fov_deg": "reveal field of view, deg (default 90)",
    "max_range": "reveal range limit, m (0 = none)",
}


def register(groups: dict[str, Any]) -> None:
    _register_train(groups["root"])
    _register_eval(groups["root"])
    _register_curve(groups["plot"])


def add_observation_args(p: argparse.ArgumentParser) -> None:
    """The observation switches and noise of the paper's studies, as flags."""
    g = p.add_argument_group("observation (overrides the policy's own observation config)")
    for name, help_ in OBS_FLAGS.items():
        g.add_argument(f"--{name.replace('_', '-')}", action="store_true", default=None,
                       help=help_)
    for name, help_ in OBS_VALUES.items():
        g.add_argument(f"--{name.replace('_', '-')}", type=float, default=None, metavar="X",
                       help=help_)


def observation_overrides(args: argparse.Namespace) -> dict[str, Any]:
    keys = list(OBS_FLAGS) + list(OBS_VALUES)
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def parse_scenes(text: str) -> tuple[str, ...]:
    from sim_node.scene import parse_scene_name

    scenes = tuple(s.strip() for s in text.split(",") if s.strip())
    if not scenes:
        raise CliError("--scenes: give at least one scene name")
    for s in scenes:
        try:
            parse_scene_name(s)
        except ValueError as e:
            raise CliError(f"--scenes: {e}") from e
    return scenes


# ---- dsgnav train ------------------------------------------------------------------------

def _register_train(root: Any) -> None:
    p = root.add_parser(
        "train", help="train the GNN policy with PPO (in-process, office-1..4)",
        description="Train the paper's GCN policy with PPO on the in-process environment. "
        "CONFIG is a TrainConfig YAML file (see configs/) or a preset: default, paper. "
        "Writes config.yaml, train_log.csv, TensorBoard events (tb/) and checkpoint.pt "
        "(atomically, every checkpoint_every_steps and at the end) into --out.")
    p.add_argument("config", metavar="CONFIG", help="YAML file or preset name")
    p.add_argument("--out", required=True, metavar="DIR", help="run directory (runs/NAME)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    p.add_argument("--init", metavar="CHECKPOINT",
                   help="start from these weights (e.g. behaviour cloning), fresh optimiser")
    p.add_argument("--steps", type=int, help="override ppo.total_steps")
    p.add_argument("--seed", type=int, help="override ppo.seed")
    p.add_argument("--num-envs", type=int, help="override ppo.num_envs")
    p.add_argument("--scenes", help="override env.scenes (comma-separated)")
    p.add_argument("--offline", metavar="FILE",
                   help="behaviour cloning on a `dsgnav dataset` file instead of PPO (CONFIG's "
                   "bc: section); the checkpoint is an --init for PPO")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_train)


def _train(args: argparse.Namespace) -> int:
    from dsgnav.config import replace
    from policy_node.train import run_training, train_config

    cfg = train_config(args.config)
    ppo = {k: v for k, v in (("total_steps", args.steps), ("seed", args.seed),
                             ("num_envs", args.num_envs)) if v is not None}
    if ppo:
        try:
            cfg = replace(cfg, ppo=replace(cfg.ppo, **ppo))
        except ValueError as e:
            raise CliError(str(e)) from e
    if args.scenes:
        cfg = replace(cfg, env=replace(cfg.env, scenes=list(parse_scenes(args.scenes))))
    if args.resume and args.init:
        raise CliError("--resume and --init exclude each other")
    if args.offline:
        from policy_node.offline import DatasetError, run_behaviour_cloning

        if args.resume:
            raise CliError("--offline and --resume exclude each other")
        try:
            summary = run_behaviour_cloning(cfg, args.offline, args.out, args.init, args.quiet)
        except DatasetError as e:
            raise CliError(str(e)) from e
        print(json.dumps(summary))
        return 0
    summary = run_training(cfg, args.out, resume=args.resume, init_checkpoint=args.init,
                           quiet=args.quiet)
    print(json.dumps(summary))
    return 0


# ---- dsgnav eval -------------------------------------------------------------------------

def _register_eval(root: Any) -> None:
    p = root.add_parser(
        "eval", help="evaluate a policy on fixed episode seeds (mean, 95%% bootstrap CI)",
        description="Run N episodes per scene with fixed per-episode seeds (start pose, "
        "targets, noise and the policy's action sampling all follow from the seed, so "
        "`dsgnav run` replays the same episodes) and report the paper's measures as mean "
        "and 95%% bootstrap CI.")
    p.add_argument("--policy", required=True,
                   help="checkpoint path, or random | bump | explorer")
    p.add_argument("--scenes", default="office-5,office-6,office-7",
                   help="comma-separated scene names (default: the test offices 5-7)")
    p.add_argument("--episodes", type=int, default=50, help="episodes per scene (50)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the episode seeds (0)")
    p.add_argument("--num-envs", type=int, default=8,
                   help="episodes run side by side (8); 1 reproduces `dsgnav run` exactly")
    p.add_argument("--greedy", action="store_true",
                   help="argmax actions instead of the paper's sampled actions")
    p.add_argument("--json", metavar="OUT", help="write the full report (every episode) here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_observation_args(p)
    p.set_defaults(func=_eval)


def build_policy(spec: str, greedy: bool, overrides: dict[str, Any]):
    """A policy factory and the observation config the environment must use for it."""
    from dsg_node.observation import ObservationConfig
    from dsgnav.config import replace
    from policy_node.policies import CheckpointError, make_policy, required_observation

    try:
        policy = make_policy(spec, greedy=greedy)
    except (CheckpointError, ValueError) as e:
        raise CliError(str(e)) from e
    base = required_observation(policy) or ObservationConfig()
    try:
        obs = replace(base, **overrides) if overrides else base
    except ValueError as e:
        raise CliError(f"observation: {e}") from e
    state = {"first": policy}

    def make():
        if state.pop("first", None) is not None:
            return policy
        return make_policy(spec, greedy=greedy)

    return make, obs


def _eval(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from policy_node.env import EnvConfig
    from policy_node.evaluate import (
        actions_digest,
        episode_seed,
        evaluation_report,
        report_markdown,
        run_episodes,
    )

    if args.episodes < 1 or args.num_envs < 1:
        raise CliError("--episodes and --num-envs must be >= 1")
    scenes = parse_scenes(args.scenes)
    overrides = observation_overrides(args)
    make, obs = build_policy(args.policy, args.greedy, overrides)
    env_cfg = EnvConfig(scenes=scenes, observation=obs)
    seeds = [episode_seed(args.seed, i) for i in range(args.episodes)]
    records = []
    bar = tqdm(total=len(scenes) * len(seeds), unit="ep", desc="eval", disable=args.quiet,
               file=sys.stderr)
    for scene in scenes:
        records += run_episodes(make, scene, seeds, env_cfg, args.num_envs,
                                on_episode=lambda r: bar.update(1))
    bar.close()
    settings = {"scenes": list(scenes), "episodes": args.episodes, "seed": args.seed,
                "num_envs": args.num_envs, "greedy": args.greedy,
                "observation_overrides": overrides, "actions_digest": actions_digest(records)}
    report = evaluation_report(args.policy, records, settings)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=1))
    print(report_markdown(report))
    return 0


# ---- dsgnav plot curve -------------------------------------------------------------------

def _register_curve(plot: Any) -> None:
    p = plot.add_parser("curve", help="learning curves of training runs (train_log.csv)",
                        description="Plot targets found, episode return and steps/s against "
                        "environment steps for one or more run directories.")
    p.add_argument("runs", nargs="+", metavar="RUN", help="run directories (runs/NAME)")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument("--labels", help="comma-separated legend labels (default: directory names)")
    p.set_defaults(func=_curve)


def _curve(args: argparse.Namespace) -> int:
    from policy_node.plots import plot_learning_curves

    labels = args.labels.split(",") if args.labels else [Path(r).name for r in args.runs]
    if len(labels) != len(args.runs):
        raise CliError("--labels: need one label per run")
    for r in args.runs:
        if not (Path(r) / "train_log.csv").is_file():
            raise CliError(f"{r}: no train_log.csv (not a training run directory)")
    plot_learning_curves([Path(r) for r in args.runs], labels, Path(args.out))
    print(f"wrote {args.out}")
    return 0
