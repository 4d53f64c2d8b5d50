"""`dsgnav plot reveal|curve|trajectory`: figures as PNG (drawn by `dsgnav_lab.figures`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import add_generator_arg, parse_generator, parse_scene


def register(root: Any) -> None:
    """`dsgnav plot reveal|curve|trajectory`."""
    plot = root.add_parser("plot", help="figures as PNG")
    plot.set_defaults(func=lambda a: plot.print_help() or 2)
    sub = plot.add_subparsers(title="plots", metavar="PLOT")
    for add in (_register_reveal, _register_curve, _register_trajectory):
        add(sub)


def _register_reveal(plot: Any) -> None:
    p = plot.add_parser(
        "reveal", help="the accumulated DSG at t = 1, 100, 400 of a coverage-walk episode"
    )
    p.add_argument("scene", help="office-1..office-7 or gen-<seed>")
    p.add_argument("--seed", type=int, default=0, help="episode seed (start place, walk)")
    p.add_argument("--out", required=True, help="output .png")
    add_generator_arg(p)
    p.set_defaults(func=_plot_reveal)


def _plot_reveal(args: argparse.Namespace) -> int:
    from dsgnav_lab.coverage_walk import coverage_walk
    from dsgnav_lab.figures.reveal import plot_reveal
    from dsgnav_lab.scenes import observation_inputs

    if not args.out.endswith(".png"):
        raise CliError(f"--out must be a .png file, got {args.out}")
    graph, fs = observation_inputs(parse_scene(args.scene), parse_generator(args.generator))
    poses = coverage_walk(graph, 400, seed=args.seed)
    out = plot_reveal(
        graph,
        fs,
        poses,
        args.out,
        seed=args.seed,
        title=f"{args.scene} (generator v{args.generator}): accumulated DSG along a coverage "
        f"walk (seed {args.seed})",
    )
    print(f"wrote {out}")
    return 0


def _register_curve(plot: Any) -> None:
    p = plot.add_parser(
        "curve",
        help="learning curves of training runs (train_log.csv)",
        description="Plot targets found, episode return and steps/s against "
        "environment steps for one or more run directories.",
    )
    p.add_argument("runs", nargs="+", metavar="RUN", help="run directories (runs/NAME)")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument("--labels", help="comma-separated legend labels (default: directory names)")
    p.set_defaults(func=_curve)


def _curve(args: argparse.Namespace) -> int:
    from dsgnav_lab.figures.curves import plot_learning_curves

    labels = args.labels.split(",") if args.labels else [Path(r).name for r in args.runs]
    if len(labels) != len(args.runs):
        raise CliError("--labels: need one label per run")
    for r in args.runs:
        if not (Path(r) / "train_log.csv").is_file():
            raise CliError(f"{r}: no train_log.csv (not a training run directory)")
    plot_learning_curves([Path(r) for r in args.runs], labels, Path(args.out))
    print(f"wrote {args.out}")
    return 0


def _register_trajectory(plot: Any) -> None:
    p = plot.add_parser(
        "trajectory",
        help="top-down robot paths of a recorded bag, with targets found",
        description="One panel per recorded episode (the first --episodes): the office "
        "floor plan of EpisodeInfo.scene_name, the path from odometry coloured by step, "
        "start and end, and the targets (filled: found).",
    )
    p.add_argument("bag", metavar="BAG", help="rosbag2 directory (or .mcap file)")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument(
        "--episodes", type=int, default=4, metavar="N", help="plot the first N episodes (4)"
    )
    p.set_defaults(func=_trajectory)


def _trajectory(args: argparse.Namespace) -> int:
    from dsgnav_lab.figures.trajectory import plot_trajectories, read_trajectories
    from record_node.bag import BagError

    if args.episodes < 1:
        raise CliError("--episodes must be >= 1")
    try:
        trs = read_trajectories(args.bag, args.episodes)
    except BagError as e:
        raise CliError(str(e)) from e
    if not trs:
        raise CliError(f"{args.bag}: no episode with at least one step")
    plot_trajectories(trs, args.out, title=f"{Path(args.bag).name}")
    for t in trs:
        if int(t.found.sum()) != t.targets_found:
            print(
                f"note: episode {t.episode_id}: {int(t.found.sum())} targets within reach of "
                f"the recorded path, status says {t.targets_found}"
            )
    print(f"wrote {args.out}")
    return 0
