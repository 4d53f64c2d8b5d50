"""`dsgnav bag info|recover`: inspect and repair recorded rosbag2 (MCAP) bags."""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from dsgnav_lab.cli.errors import CliError


def register(root: Any) -> None:
    """`dsgnav bag info|recover`."""
    bag = root.add_parser("bag", help="inspect or repair a recorded rosbag2 (MCAP) bag")
    bag.set_defaults(func=lambda a: bag.print_help() or 2)
    sub = bag.add_subparsers(title="bag commands", metavar="CMD")
    p = sub.add_parser("info", help="topics, types, counts, duration and episodes of a bag")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    p.add_argument("--json", action="store_true", help="one JSON object instead of tables")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser(
        "recover",
        help="complete a bag whose recorder was killed (SIGKILL); the original is kept "
        "beside it as NAME.mcap.truncated",
    )
    p.add_argument("bag", help="bag directory")
    p.set_defaults(func=cmd_recover)


def _bag_error(path: str, e: Exception):

    return CliError(
        str(e)
        if type(e).__name__ == "BagError"
        else f"{path}: not a readable bag ({type(e).__name__}: {e})"
    )


def cmd_info(args: argparse.Namespace) -> int:
    from record_node.info import bag_info

    try:
        info = bag_info(args.bag)
    except Exception as e:  # any failure to read is bad input: one line, exit 2
        raise _bag_error(args.bag, e) from e
    if args.json:
        print(json.dumps(info.to_json()))
        return 0
    start = (
        time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(info.start_ns / 1e9))
        if info.message_count
        else "no messages"
    )
    print(
        f"bag:       {info.path}  ({info.size_bytes / 2**20:.2f} MiB, mcap, "
        f"{info.message_count} messages)"
    )
    print(f"duration:  {info.duration_s:.3f} s  (start {start})")
    w = max([len(t.name) for t in info.topics] + [5])
    wt = max([len(t.type) for t in info.topics] + [4])
    print(f"\n{'topic':<{w}}  {'type':<{wt}}  {'count':>7}")
    for t in info.topics:
        print(f"{t.name:<{w}}  {t.type:<{wt}}  {t.count:>7}")
    if info.episodes:
        print(
            f"\n{'episode':>8}  {'scene':<12} {'gen':>3} {'seed':>20}  {'steps':>5}  {'found':>9}  "
            f"{'return':>8}  done"
        )
        for e in info.episodes:
            print(
                f"{e.episode_id:>8}  {e.scene:<12} {e.generator:>3} {e.seed:>20}  {e.steps:>5}  "
                f"{e.targets_found:>4}/{e.targets_total:<4}  {e.episode_return:>8.2f}  "
                f"{'yes' if e.done else 'no'}"
            )
    else:
        print("\nepisodes: none (no EpisodeInfo / EpisodeStatus recorded)")
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    from record_node.recover import recover_bag

    try:
        done = recover_bag(args.bag)
    except Exception as e:
        raise _bag_error(args.bag, e) from e
    print(done.summary(args.bag))
    return 0
