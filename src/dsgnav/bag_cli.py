"""`dsgnav bag info|recover` and `dsgnav replay`: the command line of the recording layer."""

from __future__ import annotations

import argparse
import json
import time


def _bag_error(path: str, e: Exception):
    from dsgnav.cli import CliError

    return CliError(str(e) if type(e).__name__ == "BagError"
                    else f"{path}: not a readable bag ({type(e).__name__}: {e})")


def cmd_info(args: argparse.Namespace) -> int:
    from dsgnav.bag import bag_info

    try:
        info = bag_info(args.bag)
    except Exception as e:  # any failure to read is bad input: one line, exit 2
        raise _bag_error(args.bag, e) from e
    if args.json:
        print(json.dumps(info.to_json()))
        return 0
    start = (time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(info.start_ns / 1e9))
             if info.message_count else "no messages")
    print(f"bag:       {info.path}  ({info.size_bytes / 2**20:.2f} MiB, mcap, "
          f"{info.message_count} messages)")
    print(f"duration:  {info.duration_s:.3f} s  (start {start})")
    w = max([len(t.name) for t in info.topics] + [5])
    wt = max([len(t.type) for t in info.topics] + [4])
    print(f"\n{'topic':<{w}}  {'type':<{wt}}  {'count':>7}")
    for t in info.topics:
        print(f"{t.name:<{w}}  {t.type:<{wt}}  {t.count:>7}")
    if info.episodes:
        print(f"\n{'episode':>8}  {'scene':<12} {'seed':>20}  {'steps':>5}  {'found':>9}  "
              f"{'return':>8}  done")
        for e in info.episodes:
            print(f"{e.episode_id:>8}  {e.scene:<12} {e.seed:>20}  {e.steps:>5}  "
                  f"{e.targets_found:>4}/{e.targets_total:<4}  {e.episode_return:>8.2f}  "
                  f"{'yes' if e.done else 'no'}")
    else:
        print("\nepisodes: none (no EpisodeInfo / EpisodeStatus recorded)")
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    from dsgnav.bag import recover

    try:
        n = recover(args.bag)
    except Exception as e:
        raise _bag_error(args.bag, e) from e
    print(f"{args.bag}: recovered {n} messages")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from dsgnav.bag import BagError
    from dsgnav.cli import CliError
    from dsgnav.replay import run_cli

    try:
        return run_cli(args.bag, args.rate, args.topics, args.loop, args.delay)
    except BagError as e:
        raise CliError(str(e)) from e


def cmd_bench_record(args: argparse.Namespace) -> int:
    from dsgnav.bag_bench import run_bench

    result = run_bench(args.steps, args.rate, args.episodes, args.out)
    print(json.dumps(result))
    return 0


def register(groups: dict) -> None:
    root = groups["root"]
    bag = root.add_parser("bag", help="inspect or repair a recorded rosbag2 (MCAP) bag")
    bag.set_defaults(func=lambda a: bag.print_help() or 2)
    sub = bag.add_subparsers(title="bag commands", metavar="CMD")
    p = sub.add_parser("info", help="topics, types, counts, duration and episodes of a bag")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    p.add_argument("--json", action="store_true", help="one JSON object instead of tables")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("recover", help="complete a bag whose recorder was killed (SIGKILL)")
    p.add_argument("bag", help="bag directory")
    p.set_defaults(func=cmd_recover)

    p = root.add_parser("replay", help="publish a bag's messages with their original timing")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                   help="only these topics (recorded or dsgnav.topics names)")
    p.add_argument("--loop", action="store_true", help="start over at the end, until Ctrl-C")
    p.add_argument("--delay", type=float, default=3.0,
                   help="wait at most this many seconds for every topic to have a subscriber "
                        "before the first message")
    p.set_defaults(func=cmd_replay)

    p = groups["bench"].add_parser(
        "record", help="bag size per episode and recorder throughput (default profile)")
    p.add_argument("--steps", type=int, default=400, help="steps per episode")
    p.add_argument("--rate", type=float, default=100.0, help="steps/s to publish (0: max)")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--out", default=None, help="keep the bag here (default: a temp dir)")
    p.add_argument("--json", action="store_true", help="(the JSON line is always printed)")
    p.set_defaults(func=cmd_bench_record)
