"""`dsgnav eval --policy P`: fixed episode seeds, mean and 95% bootstrap CI, markdown + JSON."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import (
    add_observation_args,
    build_policy,
    observation_overrides,
    parse_scenes,
    print_report,
)


def register(root: Any) -> None:
    """`dsgnav eval`."""
    _register_eval(root)


def _register_eval(root: Any) -> None:
    p = root.add_parser(
        "eval",
        help="evaluate a policy on fixed episode seeds (mean, 95%% bootstrap CI)",
        description="Run N episodes per scene with fixed per-episode seeds (start pose, "
        "targets, noise and the policy's action sampling all follow from the seed, so "
        "`dsgnav run` replays the same episodes) and report the paper's measures as mean "
        "and 95%% bootstrap CI.",
    )
    p.add_argument("--policy", required=True, help="checkpoint path, or random | bump | explorer")
    p.add_argument(
        "--scenes",
        default="office-5,office-6,office-7",
        help="comma-separated scene names (default: the test offices 5-7)",
    )
    p.add_argument("--episodes", type=int, default=50, help="episodes per scene (50)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the episode seeds (0)")
    p.add_argument(
        "--num-envs",
        type=int,
        default=8,
        help="episodes run side by side (8); 1 reproduces `dsgnav run` exactly",
    )
    p.add_argument(
        "--greedy",
        action="store_true",
        help="argmax actions instead of the paper's sampled actions",
    )
    p.add_argument("--json", metavar="OUT", help="write the full report (every episode) here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_observation_args(p)
    p.set_defaults(func=_eval)


def _eval(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from dsgnav_lab.env import EnvConfig
    from dsgnav_lab.evaluate import episode_seed, run_episodes

    if args.episodes < 1 or args.num_envs < 1:
        raise CliError("--episodes and --num-envs must be >= 1")
    scenes = parse_scenes(args.scenes)
    overrides = observation_overrides(args)
    make, obs = build_policy(args.policy, args.greedy, overrides)
    env_cfg = EnvConfig(scenes=scenes, observation=obs)
    seeds = [episode_seed(args.seed, i) for i in range(args.episodes)]
    records = []
    bar = tqdm(
        total=len(scenes) * len(seeds), unit="ep", desc="eval", disable=args.quiet, file=sys.stderr
    )
    for scene in scenes:
        records += run_episodes(
            make, scene, seeds, env_cfg, args.num_envs, on_episode=lambda r: bar.update(1)
        )
    bar.close()
    settings = {
        "scenes": list(scenes),
        "episodes": args.episodes,
        "seed": args.seed,
        "num_envs": args.num_envs,
        "greedy": args.greedy,
        "observation_overrides": overrides,
    }
    print_report(args.policy, records, settings, args.json)
    return 0
