"""Commands on recordings: `dsgnav dataset` (offline-training data) and `dsgnav plot trajectory`.

Behaviour cloning itself is `dsgnav train CONFIG --offline FILE` (policy_node.cli_learning).
Handlers import the bag reader, numpy and matplotlib lazily.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from dsgnav.cli import CliError


def register(groups: dict[str, Any]) -> None:
    _register_dataset(groups["root"])
    _register_trajectory(groups["plot"])


def _register_dataset(root: Any) -> None:
    p = root.add_parser(
        "dataset", help="extract (graph observation, action, reward, done) sequences from bags",
        description="Read recorded bags (profile `default` or `training`) and write every "
        "complete step of every episode -- the graph observation the policy saw, the action "
        "it sent, and the reward and done that followed -- into one .npz file of plain arrays "
        "(loads with allow_pickle=False), for `dsgnav train CONFIG --offline FILE`.")
    p.add_argument("bags", nargs="+", metavar="BAG", help="rosbag2 directories (or .mcap files)")
    p.add_argument("--out", required=True, metavar="FILE", help="output file (.npz)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_dataset)


def _dataset(args: argparse.Namespace) -> int:
    import numpy as np

    from dsgnav.bag import BagError
    from policy_node.offline import DatasetError, extract_dataset, save_dataset

    try:
        ds = extract_dataset(args.bags, progress=not args.quiet)
    except (DatasetError, BagError) as e:
        raise CliError(str(e)) from e
    out = save_dataset(ds, args.out)
    acts = np.bincount(ds.arrays["action"], minlength=3)
    print(json.dumps({"out": str(out), "episodes": ds.num_episodes, "samples": len(ds),
                      "actions": acts.tolist(), "bytes": out.stat().st_size}))
    return 0


def _register_trajectory(plot: Any) -> None:
    p = plot.add_parser(
        "trajectory", help="top-down robot paths of a recorded bag, with targets found",
        description="One panel per recorded episode (the first --episodes): the office "
        "floor plan of EpisodeInfo.scene_name, the path from odometry coloured by step, "
        "start and end, and the targets (filled: found).")
    p.add_argument("bag", metavar="BAG", help="rosbag2 directory (or .mcap file)")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument("--episodes", type=int, default=4, metavar="N",
                   help="plot the first N episodes (4)")
    p.set_defaults(func=_trajectory)


def _trajectory(args: argparse.Namespace) -> int:
    from dsgnav.bag import BagError
    from policy_node.trajectory import plot_trajectories, read_trajectories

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
            print(f"note: episode {t.episode_id}: {int(t.found.sum())} targets within reach of "
                  f"the recorded path, status says {t.targets_found}")
    print(f"wrote {args.out}")
    return 0
