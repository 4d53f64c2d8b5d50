"""`dsgnav eval --policy P`: fixed episode seeds, mean and 95% bootstrap CI, markdown + JSON."""

from __future__ import annotations

import argparse
from typing import Any

from dsgnav_lab.cli.options import (
    POLICY_HELP,
    add_generator_arg,
    add_observation_args,
    check_json,
    envs_int,
    observation_overrides,
    parse_generator,
    parse_policy,
    parse_scenes,
    policy_observation,
    positive_int,
    save_json,
    seed_int,
    write_report,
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
        "and 95% bootstrap CI.",
    )
    p.add_argument("--policy", required=True, help=POLICY_HELP)
    p.add_argument(
        "--scenes",
        default="office-5,office-6,office-7",
        help="comma-separated scene names (default: the test offices 5-7)",
    )
    p.add_argument("--episodes", type=positive_int, default=50, help="episodes per scene (50)")
    p.add_argument("--seed", type=seed_int, default=0, help="base seed of the episode seeds (0)")
    add_generator_arg(p)
    p.add_argument(
        "--num-envs",
        type=envs_int,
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
    from dsgnav_lab.evaluate import evaluate

    generator = parse_generator(args.generator)  # before the heavy imports: a quick error
    scenes = parse_scenes(args.scenes)
    overrides = observation_overrides(args)
    policy = parse_policy(args.policy)
    policy_observation(policy, overrides)  # a combination the policy cannot take: one line
    json_out = check_json(args.json, [args.policy] if policy.learned else [])  # before any work
    report = evaluate(
        policy,
        scenes,
        episodes=args.episodes,
        seed=args.seed,
        generator=generator,
        num_envs=args.num_envs,
        greedy=args.greedy,
        overrides=overrides,
        quiet=args.quiet,
    )
    write_report(report)
    save_json(report, json_out)
    return 0
