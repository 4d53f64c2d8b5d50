"""`dsgnav eval --policy P`: fixed episode seeds, mean and 95% bootstrap CI, markdown + JSON."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import (
    add_generator_arg,
    add_observation_args,
    build_policy,
    checkpoint_generator,
    checkpoint_visual,
    eval_report,
    note_generator,
    observation_overrides,
    parse_generator,
    parse_scenes,
    refuse_missing_action_layer,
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
    p.add_argument(
        "--policy",
        required=True,
        help="checkpoint path, or random | bump | explorer, or the privileged reference "
        "agents oracle | sweeper (they read the simulator's ground truth)",
    )
    p.add_argument(
        "--scenes",
        default="office-5,office-6,office-7",
        help="comma-separated scene names (default: the test offices 5-7)",
    )
    p.add_argument("--episodes", type=int, default=50, help="episodes per scene (50)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the episode seeds (0)")
    add_generator_arg(p)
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
    if args.episodes < 1 or args.num_envs < 1:
        raise CliError("--episodes and --num-envs must be >= 1")
    generator = parse_generator(args.generator)  # before the heavy imports: a quick error
    overrides = observation_overrides(args)
    refuse_missing_action_layer(args.policy, overrides)
    report = evaluate(
        args.policy,
        parse_scenes(args.scenes),
        episodes=args.episodes,
        seed=args.seed,
        generator=generator,
        num_envs=args.num_envs,
        greedy=args.greedy,
        overrides=overrides,
        quiet=args.quiet,
    )
    write_report(report, args.json)
    return 0


def evaluate(
    policy: str,
    scenes: Sequence[str],
    episodes: int = 50,
    seed: int = 0,
    generator: int | None = None,
    num_envs: int = 8,
    greedy: bool = False,
    overrides: dict[str, Any] | None = None,
    quiet: bool = False,
    done: dict[str, list] | None = None,
    on_scene: Callable[[str, list], None] | None = None,
) -> dict[str, Any]:
    """What `dsgnav eval` computes: the report its `--json` writes (`eval_report`).

    `done` holds the episode records of scenes already evaluated (they are not run
    again; every episode depends only on its scene and seed, so the report is the same);
    `on_scene(scene, records)` is called as each scene finishes (`dsgnav experiment`
    keeps them, so an interrupted evaluation resumes scene by scene). `generator` None
    means the current version (`sim_node.layout.GENERATOR_VERSION`)."""
    from tqdm import tqdm

    from dsgnav.config import replace
    from dsgnav_lab.env import EnvConfig
    from dsgnav_lab.evaluate import episode_seed, run_episodes
    from sim_node.layout import GENERATOR_VERSION

    generator = parse_generator(GENERATOR_VERSION if generator is None else generator)
    overrides = dict(overrides or {})
    done = dict(done or {})
    make, obs = build_policy(policy, greedy, overrides)
    trained_on = checkpoint_generator(policy)
    note_generator(trained_on, generator)
    visual = checkpoint_visual(policy)  # an image baseline sees rendered images, no graph
    if visual and overrides:
        raise CliError(
            f"observation options ({', '.join(overrides)}) change the graph observation; "
            f"{policy} is an image policy ({visual})"
        )
    base = EnvConfig()
    env_cfg = EnvConfig(
        scenes=tuple(scenes),
        sim=replace(base.sim, generator=generator),
        observation=obs,
        visual=visual,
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
    if trained_on is not None:
        settings["trained_on_generator"] = trained_on
    return eval_report(policy, records, settings)
