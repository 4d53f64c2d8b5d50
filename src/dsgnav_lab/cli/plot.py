"""`dsgnav plot reveal|curve|trajectory`: figures as PNG (drawn by `dsgnav_lab.figures`)."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from dsgnav_lab.cli.dataset import bag_inputs
from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import (
    add_generator_arg,
    nonneg_int,
    parse_generator,
    parse_scene,
    positive_int,
    seed_int,
)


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
    p.add_argument("--seed", type=seed_int, default=0, help="episode seed (start place, walk)")
    p.add_argument("--out", required=True, help="output .png")
    add_generator_arg(p)
    p.set_defaults(func=_plot_reveal)


def _plot_reveal(args: argparse.Namespace) -> int:
    from dsgnav_lab.coverage_walk import coverage_walk
    from dsgnav_lab.figures.reveal import plot_reveal
    from dsgnav_lab.scenes import observation_inputs

    if not args.out.endswith(".png"):
        raise CliError(f"--out must be a .png file, got {args.out}")
    out = check_png(args.out)
    graph, fs = observation_inputs(parse_scene(args.scene), parse_generator(args.generator))
    poses = coverage_walk(graph, 400, seed=args.seed)
    with replacing_png(out) as tmp:
        plot_reveal(
            graph,
            fs,
            poses,
            tmp,
            seed=args.seed,
            title=f"{args.scene} (generator v{args.generator}): accumulated DSG along a "
            f"coverage walk (seed {args.seed})",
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
    out = check_png(args.out, [Path(r) / "train_log.csv" for r in args.runs])
    with replacing_png(out) as tmp:
        plot_learning_curves([Path(r) for r in args.runs], labels, tmp)
    print(f"wrote {args.out}")
    return 0


def _register_trajectory(plot: Any) -> None:
    p = plot.add_parser(
        "trajectory",
        help="top-down robot paths of recorded bags or evaluation reports, with targets",
        description="One panel per episode: the office floor plan, the path coloured by "
        "step, start and end, and the targets (filled: found). A SOURCE is a recorded bag "
        "(its first --episodes episodes: the path from odometry) or a `dsgnav eval --json` "
        "report (episode --episode of it, replayed through the simulator from its seed and "
        "actions); several sources give one panel each, e.g. three policies on one seed.",
    )
    p.add_argument(
        "sources", nargs="+", metavar="SOURCE", help="rosbag2 directory, .mcap file or eval .json"
    )
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument(
        "--episodes",
        type=positive_int,
        default=4,
        metavar="N",
        help="bags: the first N episodes (4)",
    )
    p.add_argument(
        "--episode", type=nonneg_int, default=0, metavar="K", help="reports: episode K of each (0)"
    )
    p.add_argument("--labels", help="reports: comma-separated panel labels (default: policies)")
    p.add_argument(
        "--style",
        choices=("dsgnav", "paper"),
        default="dsgnav",
        help="room colours: by room class (dsgnav) or target green / distractor orange (paper)",
    )
    p.set_defaults(func=_trajectory)


def _trajectory(args: argparse.Namespace) -> int:
    from dsgnav_lab.figures.trajectory import (
        ReportError,
        plot_trajectories,
        read_trajectories,
        report_trajectories,
    )
    from record_node.bag import BagError

    if args.episodes < 1 or args.episode < 0:
        raise CliError("--episodes must be >= 1 and --episode >= 0")
    labels = [s.strip() for s in args.labels.split(",")] if args.labels else []
    if labels and len(labels) != len(args.sources):
        raise CliError(f"--labels: give one per source ({len(args.sources)}), got {len(labels)}")
    out = check_png(args.out, bag_inputs(args.sources))  # a bag, an .mcap or a report
    trs = []
    for i, source in enumerate(args.sources):
        try:
            if source.endswith(".json"):
                label = labels[i] if labels else ""
                trs += report_trajectories(source, [args.episode], label)
            else:
                got = read_trajectories(source, args.episodes)
                if not got:
                    raise CliError(f"{source}: no episode with at least one step")
                trs += got
        except (BagError, ReportError) as e:
            raise CliError(str(e)) from e
    title = ", ".join(Path(s).name for s in args.sources)
    with replacing_png(out) as tmp:
        plot_trajectories(trs, tmp, title=title, style=args.style)
    for t in trs:
        if int(t.found.sum()) != t.targets_found:
            print(
                f"note: episode {t.episode_id}: {int(t.found.sum())} targets within reach of "
                f"the recorded path, status says {t.targets_found}"
            )
    print(f"wrote {args.out}")
    return 0


def check_png(path: str, inputs: list[Path] | tuple[()] = ()) -> Path:
    """--out of a figure: a file this command may write (or replace), checked before the
    figure is drawn, and none of the files or bags it is drawn from."""
    from dsgnav.files import OutputPathError, check_output_file

    try:
        return check_output_file(path, inputs, what="--out")
    except OutputPathError as e:
        raise CliError(str(e)) from e


@contextlib.contextmanager
def replacing_png(path: Path) -> Iterator[Path]:
    """A temporary name the figure is drawn to, renamed over `path` when it is complete
    (`dsgnav.files.replacing`): a reader sees the old figure or the new one, never half."""
    from dsgnav.files import replacing

    try:
        with replacing(path) as tmp:
            yield tmp
    except OSError as e:
        raise CliError(f"--out: cannot write {path} ({e.strerror or e})") from e
