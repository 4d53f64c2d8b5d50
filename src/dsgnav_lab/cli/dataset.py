"""`dsgnav dataset BAG... --out FILE`: (graph observation, action, reward, done) sequences
for offline training (`dsgnav train CONFIG --offline FILE`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from dsgnav_lab.cli.errors import CliError


def register(root: Any) -> None:
    """`dsgnav dataset`."""
    _register_dataset(root)


def _register_dataset(root: Any) -> None:
    p = root.add_parser(
        "dataset",
        help="extract (graph observation, action, reward, done) sequences from bags",
        description="Read recorded bags (profile `default` or `training`) and write every "
        "complete step of every episode -- the graph observation the policy saw, the action "
        "it sent, and the reward and done that followed -- into one .npz file of plain arrays "
        "(loads with allow_pickle=False), for `dsgnav train CONFIG --offline FILE`.",
    )
    p.add_argument("bags", nargs="+", metavar="BAG", help="rosbag2 directories (or .mcap files)")
    p.add_argument("--out", required=True, metavar="FILE", help="output file (.npz)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_dataset)


def _dataset(args: argparse.Namespace) -> int:
    import numpy as np

    from dsgnav.actions import NUM_ACTIONS
    from dsgnav_lab.offline import DatasetError, extract_dataset, save_dataset
    from record_node.bag import BagError

    out_path = _check_out(args.out, args.bags)  # before reading a single bag
    try:
        ds = extract_dataset(args.bags, progress=not args.quiet)
    except (DatasetError, BagError) as e:
        raise CliError(str(e)) from e
    try:
        out = save_dataset(ds, out_path)
    except OSError as e:
        raise CliError(f"--out: cannot write {out_path} ({e.strerror or e})") from e
    acts = np.bincount(ds.arrays["action"], minlength=NUM_ACTIONS)
    print(
        json.dumps(
            {
                "out": str(out),
                "episodes": ds.num_episodes,
                "samples": len(ds),
                "actions": acts.tolist(),
                "bytes": out.stat().st_size,
            }
        )
    )
    return 0


def bag_inputs(bags: list[str]) -> list[Path]:
    """What a bag argument stands for: a bag directory, or an .mcap file and the bag
    directory around it (a file written into a bag changes the bag)."""
    out = []
    for b in map(Path, bags):
        out.append(b)
        if b.is_file() and (b.parent / "metadata.yaml").is_file():
            out.append(b.parent)
    return out


def _check_out(path: str, bags: list[str]) -> Path:
    """--out: a file this command may write (or replace), never a bag nor inside one."""
    from dsgnav.files import OutputPathError, check_output_file

    try:
        return check_output_file(path, bag_inputs(bags), what="--out")
    except OutputPathError as e:
        raise CliError(str(e)) from e
