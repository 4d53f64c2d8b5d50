"""Commands that compose the simulator's scenes with dsg_node: `dsgnav bench dsg` and
`dsgnav plot reveal`. They live here because dsg_node must not import sim_node."""

from __future__ import annotations

import argparse
import json
from typing import Any

from dsgnav.cli import CliError


def register(groups: dict[str, Any]) -> None:
    """Add the DSG benchmark and the reveal figure to the `dsgnav` dispatcher."""
    b = groups["bench"].add_parser(
        "dsg",
        help="reveal + graph observation ms per step (one core, coverage-walk episodes)",
        description="Times dsg_node's reveal + graph observation per step over full episodes "
        "along coverage walks of the place graph (a path that keeps entering new rooms), "
        "and reports the accumulated DSG sizes and the receptive-field pruning ratio.",
    )
    b.add_argument("--json", action="store_true", help="print only the JSON line")
    b.add_argument("--scene", default="office-6", help="scene (office-6)")
    b.add_argument("--episodes", type=int, default=5, help="episodes (5)")
    b.add_argument("--steps", type=int, default=400, help="steps per episode (400)")
    b.add_argument("--repeats", type=int, default=3, help="repeats, medians reported (3)")
    b.set_defaults(func=_bench_dsg)
    p = groups["plot"].add_parser(
        "reveal", help="the accumulated DSG at t = 1, 100, 400 of a coverage-walk episode"
    )
    p.add_argument("scene", help="office-1..office-7 or gen-<seed>")
    p.add_argument("--seed", type=int, default=0, help="episode seed (start place, walk)")
    p.add_argument("--out", required=True, help="output .png")
    p.set_defaults(func=_plot_reveal)


def scene_observation_inputs(name: str):
    """(SceneGraph, EsdfFreeSpace) of a simulator scene: its ground-truth DSG and ESDF."""
    from dsg_node.dsg import SceneGraph
    from dsg_node.free_space import EsdfFreeSpace
    from sim_node.scene import load_scene, parse_scene_name

    try:
        parse_scene_name(name)
    except ValueError as e:
        raise CliError(str(e)) from e
    scene = load_scene(name)
    graph = SceneGraph.from_binary(scene.gt_dsg_binary())
    return graph, EsdfFreeSpace(scene.esdf, scene.resolution, scene.origin)


def _bench_dsg(args: argparse.Namespace) -> int:
    from dsg_node.bench import run_observation_bench

    if min(args.episodes, args.steps, args.repeats) < 1:
        raise CliError("--episodes, --steps and --repeats must be positive")
    graph, fs = scene_observation_inputs(args.scene)
    result = {"scene": args.scene}
    result.update(
        run_observation_bench(
            graph,
            fs,
            episodes=args.episodes,
            steps=args.steps,
            repeats=args.repeats,
            progress=not args.json,
        )
    )
    if not args.json:
        for k, v in result.items():
            print(f"{k:28s} {v}")
    print(json.dumps(result))
    return 0


def _plot_reveal(args: argparse.Namespace) -> int:
    from dsg_node.coverage import coverage_walk
    from dsg_node.plot import plot_reveal

    if not args.out.endswith(".png"):
        raise CliError(f"--out must be a .png file, got {args.out}")
    graph, fs = scene_observation_inputs(args.scene)
    poses = coverage_walk(graph, 400, seed=args.seed)
    out = plot_reveal(
        graph,
        fs,
        poses,
        args.out,
        seed=args.seed,
        title=f"{args.scene}: accumulated DSG along a coverage walk (seed {args.seed})",
    )
    print(f"wrote {out}")
    return 0
